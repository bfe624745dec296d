"""Host values onto the device, and copies of device trees, without compiling anything.

Outside a trace, ``jnp.asarray(numpy_array)``, ``jnp.array(x, copy=True)`` and ``jnp.zeros``
each run one primitive op by op, and JAX compiles a program for every shape and dtype it meets
(``stage``, ``copy``, ``broadcast_in_dim``): about 0.1 s apiece, some seventy of them when a
run starts. ``jax.device_put`` moves or copies the same values without a compilation.
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np
from numpy.typing import DTypeLike

__all__ = ["device_copies", "to_device"]


def to_device(value: Any, dtype: DTypeLike | None = None) -> jax.Array:
    """``value`` (a host array or scalar) as a device array of ``dtype`` (default: its own,
    float64 and int64 narrowed as JAX does without x64): what ``jnp.asarray`` gives."""
    return jax.device_put(np.asarray(value, dtype))


def device_copies(tree: Any) -> Any:
    """Every leaf of ``tree`` (device or host arrays) as a new device array of its own, never
    an alias of the input (as ``jnp.array(x, copy=True)``): donating updates may then consume
    one without touching the other."""
    return jax.tree_util.tree_map(lambda x: jax.device_put(x, may_alias=False), tree)
