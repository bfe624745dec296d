"""A nested tree of arrays and plain values <-> a JSON skeleton plus a list of arrays.

Used by the checkpoint container (:mod:`cosil.runs.checkpoint`). Tree nodes are JSON objects
with a type tag ``"t"``: ``dict`` (keys kept in order, str or int), ``list``, ``tuple``,
``namedtuple`` (optax optimiser states only), ``none``, ``bool``, ``int`` (any size), ``float``
(``float.hex``: bit exact, inf/nan included), ``str``, ``bytes``, ``nd`` (numpy array), ``np``
(numpy scalar), ``jax`` (a JAX array) and ``jaxkey`` (a typed PRNG key: key data + impl name).

Data is data: decoding never imports a module or calls anything a file names. A ``namedtuple``
node is rebuilt only when its class is in a fixed allow-list (optax's public optimiser states);
anything else raises :class:`MalformedTree`.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

_SCALARS = {"bool": bool, "int": int, "str": str}


def _is_jax_array(x: Any) -> bool:
    return (
        type(x).__module__.startswith(("jax", "jaxlib"))
        and hasattr(x, "dtype")
        and hasattr(x, "shape")
    )


#: Array kinds a checkpoint holds: bool, integers, floats, complex (no strings, void, dates
#: or objects). Saving checks what loading checks (:func:`is_numeric`): every checkpoint
#: written loads.
NUMERIC_KINDS = "biufc"


def is_numeric(dtype: np.dtype) -> bool:
    """Whether a checkpoint may hold arrays of ``dtype`` (checked on saving and on loading)."""
    return dtype.kind in NUMERIC_KINDS and dtype.itemsize > 0


def _check_dtype(dtype: np.dtype, where: str) -> None:
    if not is_numeric(dtype):
        raise TypeError(
            f"{where}: arrays of dtype {dtype} cannot be checkpointed "
            "(plain numeric dtypes only: bool, integer, float, complex)"
        )


class Encoder:
    def __init__(self) -> None:
        self.arrays: list[np.ndarray] = []

    def _array(self, a: np.ndarray, where: str) -> int:
        _check_dtype(a.dtype, where)
        self.arrays.append(np.ascontiguousarray(a).reshape(a.shape))
        return len(self.arrays) - 1

    def encode(self, x: Any, where: str) -> dict[str, Any]:
        # bool before int: bool is a subclass of int.
        if x is None:
            return {"t": "none"}
        if isinstance(x, bool):
            return {"t": "bool", "v": x}
        if isinstance(x, int) and not isinstance(x, np.generic):
            return {"t": "int", "v": int(x)}
        if isinstance(x, float) and not isinstance(x, np.generic):
            return {"t": "float", "v": float(x).hex()}
        if isinstance(x, str):
            return {"t": "str", "v": x}
        if isinstance(x, bytes | bytearray):
            return {"t": "bytes", "i": self._array(np.frombuffer(bytes(x), np.uint8), where)}
        if isinstance(x, np.ndarray):
            return {"t": "nd", "i": self._array(x, where)}
        if isinstance(x, np.generic):
            return {"t": "np", "i": self._array(np.asarray(x), where)}
        if _is_jax_array(x):
            return self._jax(x, where)
        if isinstance(x, dict):
            keys, values = [], []
            for k, v in x.items():
                if isinstance(k, bool) or not isinstance(k, str | int):
                    raise TypeError(f"{where}: dict key {k!r} must be str or int")
                keys.append(k)
                values.append(self.encode(v, f"{where}[{k!r}]"))
            return {"t": "dict", "k": keys, "v": values}
        if isinstance(x, tuple) and hasattr(x, "_fields"):
            cls = type(x)
            return {
                "t": "namedtuple",
                "cls": f"{cls.__module__}:{cls.__qualname__}",
                "f": list(x._fields),
                "v": [self.encode(v, f"{where}.{f}") for f, v in zip(x._fields, x, strict=True)],
            }
        if isinstance(x, tuple | list):
            tag = "tuple" if isinstance(x, tuple) else "list"
            if type(x) not in (tuple, list):
                raise TypeError(f"{where}: {type(x).__name__} (a {tag} subclass) is not supported")
            return {"t": tag, "v": [self.encode(v, f"{where}[{i}]") for i, v in enumerate(x)]}
        raise TypeError(
            f"{where}: cannot checkpoint a value of type {type(x).__qualname__}; "
            "use dicts, lists, tuples, scalars, strings and numpy/JAX arrays"
        )

    def _jax(self, x: Any, where: str) -> dict[str, Any]:
        import jax

        if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key):
            impl = str(jax.random.key_impl(x))
            data = np.asarray(jax.random.key_data(x))
            return {"t": "jaxkey", "impl": impl, "i": self._array(data, where)}
        return {"t": "jax", "i": self._array(np.asarray(x), where)}


@functools.cache
def _allowed_namedtuples() -> dict[str, type]:
    """The namedtuple classes a checkpoint may hold: optax's public optimiser states.

    Decoding never imports or looks up a name written in the file: a ``namedtuple`` node is
    rebuilt only if its class is in this fixed table (built from modules cosil imports anyway).
    """
    import optax

    table = {}
    for obj in vars(optax).values():
        if isinstance(obj, type) and issubclass(obj, tuple) and hasattr(obj, "_fields"):
            table[f"{obj.__module__}:{obj.__qualname__}"] = obj
    return table


def _namedtuple_class(spec: Any, fields: Any) -> type:
    cls = _allowed_namedtuples().get(spec) if isinstance(spec, str) else None
    if cls is None or list(cls._fields) != fields:
        raise MalformedTree(
            f"namedtuple class {spec!r} is not one cosil restores "
            "(allowed: optax's optimiser states with their own fields)"
        )
    return cls


class MalformedTree(Exception):
    """A tree node that is not what ``_Encoder`` writes (raised as CheckpointError)."""


def _array_at(node: dict[str, Any], arrays: list[np.ndarray]) -> np.ndarray:
    i = node.get("i")
    if not isinstance(i, int) or isinstance(i, bool) or not 0 <= i < len(arrays):
        raise MalformedTree(f"array index {i!r} out of range (the file has {len(arrays)} arrays)")
    return arrays[i]


def _decode(node: Any, arrays: list[np.ndarray]) -> Any:
    if not isinstance(node, dict) or not isinstance(node.get("t"), str):
        raise MalformedTree(f"tree node {str(node)[:60]!r} is not a tagged object")
    t = node["t"]
    if t == "none":
        return None
    if t in _SCALARS:
        v = node.get("v")
        if type(v) is not _SCALARS[t]:
            raise MalformedTree(f"a {t} node holds {type(v).__name__}")
        return v
    if t == "float":
        return float.fromhex(str(node.get("v")))
    if t == "bytes":
        return _array_at(node, arrays).tobytes()
    if t == "nd":
        return _array_at(node, arrays)
    if t == "np":
        return _array_at(node, arrays)[()]
    if t in ("dict", "list", "tuple", "namedtuple"):
        return _decode_container(node, arrays)
    if t == "jax":
        import jax

        return jax.device_put(_array_at(node, arrays))
    if t == "jaxkey":
        import jax

        return jax.random.wrap_key_data(_array_at(node, arrays), impl=str(node.get("impl")))
    raise MalformedTree(f"unknown node type {t!r}")


def _decode_container(node: dict[str, Any], arrays: list[np.ndarray]) -> Any:
    t, values = node["t"], node.get("v")
    if not isinstance(values, list):
        raise MalformedTree(f"a {t} node has no list of values")
    items = [_decode(v, arrays) for v in values]
    if t == "list":
        return items
    if t == "tuple":
        return tuple(items)
    if t == "dict":
        keys = node.get("k")
        if not isinstance(keys, list) or len(keys) != len(items):
            raise MalformedTree("a dict node's keys do not match its values")
        if any(isinstance(k, bool) or not isinstance(k, str | int) for k in keys):
            raise MalformedTree("a dict key is neither str nor int")
        return dict(zip(keys, items, strict=True))
    cls = _namedtuple_class(node.get("cls"), node.get("f"))
    if len(items) != len(cls._fields):
        raise MalformedTree(f"{node.get('cls')!r} has {len(items)} values")
    return cls(*items)


def encode_tree(tree: Any) -> tuple[dict[str, Any], list[np.ndarray]]:
    """The JSON skeleton of ``tree`` and the arrays it references by index."""
    encoder = Encoder()
    return encoder.encode(tree, "tree"), encoder.arrays


def decode_tree(skeleton: Any, arrays: list[np.ndarray]) -> Any:
    """The tree ``encode_tree`` described (raises ``MalformedTree`` on anything else)."""
    return _decode(skeleton, arrays)
