"""Data is data: checkpoint files are decoded without importing or calling anything they name.

Every crafted file below has a valid SHA-256 trailer (anyone can recompute one), so only the
decoder stands between it and the process.
"""

from __future__ import annotations

import hashlib
import json
import struct
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosil.runs.checkpoint import MAGIC, CheckpointError, load_tree, save_tree

SETTINGS = settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def craft(path: Path, header: dict, payload: bytes = b"") -> Path:
    """A file in the checkpoint layout with ``header`` and a correct digest."""
    raw = json.dumps(header).encode()
    raw += b" " * ((-(len(MAGIC) + 8 + len(raw))) % 64)
    body = MAGIC + struct.pack("<Q", len(raw)) + raw + payload
    path.write_bytes(body + hashlib.sha256(body).digest())
    return path


def plant_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[str, Path]:
    """An importable module that leaves a marker file when imported."""
    marker = tmp_path / "imported"
    name = "cosil_planted_payload"
    (tmp_path / f"{name}.py").write_text(
        f"import pathlib\npathlib.Path({str(marker)!r}).write_text('ran')\n"
        "class Payload(tuple):\n    _fields = ('a',)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    return name, marker


@pytest.mark.parametrize(
    "node",
    [
        {"t": "namedtuple", "cls": "MODULE:Payload", "f": ["a"], "v": [{"t": "none"}]},
        {"t": "namedtuple", "cls": "os:system", "f": [], "v": []},
        {"t": "MODULE", "v": 1},
        {"t": "jaxkey", "impl": "MODULE", "i": 0},
    ],
)
def test_a_crafted_file_naming_a_module_imports_nothing(tmp_path, monkeypatch, node) -> None:
    name, marker = plant_module(tmp_path, monkeypatch)
    node = json.loads(json.dumps(node).replace("MODULE", name))
    path = craft(tmp_path / "evil.cosil", {"format": 1, "meta": {}, "tree": node, "arrays": []})
    with pytest.raises(CheckpointError, match="evil.cosil"):
        load_tree(path)
    assert name not in sys.modules and not marker.exists()


def test_object_dtypes_and_arrays_outside_the_file_are_refused(tmp_path) -> None:
    for i, entry in enumerate(
        [
            {"dtype": "|O", "shape": [1], "offset": 0, "nbytes": 8},
            {"dtype": "<f4", "shape": [1000], "offset": 64, "nbytes": 4000},
            {"dtype": "<f4", "shape": [-1], "offset": 64, "nbytes": 4},
        ]
    ):
        header = {"format": 1, "meta": {}, "tree": {"t": "nd", "i": 0}, "arrays": [entry]}
        path = craft(tmp_path / f"a{i}.cosil", header, b"\0" * 64)
        with pytest.raises(CheckpointError, match=f"a{i}.cosil"):
            load_tree(path)


@pytest.fixture(scope="module")
def real_checkpoint(tmp_path_factory) -> bytes:
    import optax

    params = {"w": np.arange(12, dtype=np.float32).reshape(3, 4), "b": np.zeros(4)}
    tree = {"params": params, "opt": optax.adam(1e-3).init(params), "step": 3, "tag": "x"}
    path = tmp_path_factory.mktemp("ck") / "real.cosil"
    save_tree(path, tree, meta={"episode": 1})
    return path.read_bytes()


def _load_or_clear_error(path: Path) -> None:
    modules = set(sys.modules)
    try:
        load_tree(path)
    except CheckpointError as exc:
        assert path.name in str(exc)
    assert set(sys.modules) == modules  # decoding imported nothing


@SETTINGS
@given(data=st.data())
def test_truncations_and_byte_flips_raise_only_checkpoint_error(
    tmp_path, real_checkpoint, data
) -> None:
    blob = bytearray(real_checkpoint)
    cut = data.draw(st.integers(0, len(blob)), label="length")
    blob = blob[:cut]
    for _ in range(data.draw(st.integers(0, 4), label="flips")):
        if blob:
            i = data.draw(st.integers(0, len(blob) - 1))
            blob[i] ^= data.draw(st.integers(1, 255))
    path = tmp_path / "fuzz.cosil"
    path.write_bytes(bytes(blob))
    _load_or_clear_error(path)


JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 5) | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner),
    max_leaves=12,
)


@SETTINGS
@given(data=st.data())
def test_a_rewritten_header_with_a_valid_digest_raises_only_checkpoint_error(
    tmp_path, real_checkpoint, data
) -> None:
    """The attacker's case: the header edited at random and the digest recomputed."""
    hlen = struct.unpack("<Q", real_checkpoint[8:16])[0]
    header = json.loads(real_checkpoint[16 : 16 + hlen])
    payload = real_checkpoint[16 + hlen : -32]
    for _ in range(data.draw(st.integers(1, 3), label="edits")):
        node, key = header, None
        while isinstance(node, dict | list) and node and data.draw(st.booleans()):
            key = data.draw(
                st.sampled_from(list(node) if isinstance(node, dict) else range(len(node)))
            )
            parent, node = node, node[key]
        if key is not None:
            parent[key] = data.draw(JSON)
    path = craft(tmp_path / "edited.cosil", header, payload)
    _load_or_clear_error(path)
