"""Host values onto the device and copies of device trees compile nothing (jnp's op-by-op
equivalents compile a program per shape and dtype), and copies never alias their input."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from cosil.agents.device_replay import DeviceReplay, empty_buffer
from cosil.agents.transfer import device_copies, to_device


class Compilations:
    """Counts XLA compilations while active (JAX's public monitoring events)."""

    count = 0
    active = False

    def __enter__(self):
        Compilations.count, Compilations.active = 0, True
        return self

    def __exit__(self, *exc):
        Compilations.active = False


def _listener(event: str, duration: float, **kwargs) -> None:
    if Compilations.active and event == "/jax/core/compile/backend_compile_duration":
        Compilations.count += 1


jax.monitoring.register_event_duration_secs_listener(_listener)


def test_to_device_and_device_copies_compile_nothing_where_jnp_does():
    host = np.arange(7 * 13 * 3, dtype=np.float64).reshape(7, 13, 3)  # shapes no other test uses
    with Compilations() as c:
        x = to_device(host)
        y = device_copies({"a": x, "b": [to_device(np.int32(5)), host[:, :2]]})
    assert c.count == 0
    assert x.dtype == jnp.asarray(host).dtype == np.float32  # narrowed as jnp does
    np.testing.assert_array_equal(np.asarray(y["a"]), host.astype(np.float32))
    assert y["a"].unsafe_buffer_pointer() != x.unsafe_buffer_pointer()
    assert int(y["b"][0]) == 5 and y["b"][1].shape == (7, 2, 3)
    with Compilations() as c:  # the control: the op-by-op copy of a new shape compiles
        jnp.array(jnp.ones((7, 13, 4)), copy=True)
    assert c.count > 0


def test_a_buffer_of_a_new_layout_compiles_once_and_restores_in_one_call():
    layout = {"obs": (11,), "act": (5,), "rew": ()}
    with Compilations() as c:
        buf = empty_buffer(17, layout)
    assert c.count == 1  # all columns (and the pointer and size) in one call
    assert buf.ptr.unsafe_buffer_pointer() != buf.size.unsafe_buffer_pointer()  # donatable
    replay = DeviceReplay(17, layout)
    rows = {k: np.full((3, *s), i + 1.0) for i, (k, s) in enumerate(layout.items())}
    with Compilations() as c:
        replay.load(rows, ptr=3, size=3, at=np.array([0, 1, 2]))
    assert c.count == 1
    got = replay.rows()
    for k, v in rows.items():
        np.testing.assert_array_equal(got[k], v.astype(np.float32))
    assert (replay.ptr, replay.size) == (3, 3)
