"""Random numbers for the optimisers: a Philox bit generator seeded from a JAX key.

Why not ``jax.random.uniform``: on XLA:CPU the compile time of the threefry generator grows with
the drawn shape (about 5 s for a 100 x 2 x 30 x 3 draw on this machine's 2 cores, versus 0.3 s
here), and it dominated every short optimiser run and test. ``lax.rng_bit_generator`` with the
Philox algorithm is a counter-based generator of the same statistical quality whose state is
threaded explicitly, so the optimisers stay pure functions of their key: same key, same result.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

_PHILOX = lax.RandomAlgorithm.RNG_PHILOX


def key_words(key: jax.Array) -> jax.Array:
    """The key's raw data as uint32 words (typed keys and legacy uint32 keys alike)."""
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.key_data(key)
    return jnp.asarray(key).reshape(-1).astype(jnp.uint32)


def philox_state(key: jax.Array) -> jax.Array:
    """Philox state ``uint32[4]`` (64-bit key + 64-bit counter) from a JAX key."""
    words = key_words(key)
    if words.shape[0] > 4:
        # Longer key data (custom impls): fold the extra words into the first four.
        pad = (-words.shape[0]) % 4
        words = jnp.bitwise_xor.reduce(jnp.pad(words, (0, pad)).reshape(-1, 4), axis=0)
    return jnp.zeros(4, jnp.uint32).at[: words.shape[0]].set(words)


def uniform(state: jax.Array, shape: tuple[int, ...]) -> tuple[jax.Array, jax.Array]:
    """Draw float32 ``U[0, 1)`` of ``shape``; returns (next state, samples)."""
    state, bits = lax.rng_bit_generator(state, shape, dtype=jnp.uint32, algorithm=_PHILOX)
    # 23 random mantissa bits under exponent 0 give a float in [1, 2); subtract 1.
    floats = lax.bitcast_convert_type((bits >> 9) | jnp.uint32(0x3F800000), jnp.float32)
    return state, floats - 1.0


def numpy_generator(key: jax.Array) -> np.random.Generator:
    """A host-side numpy generator determined by the key (for ``cma`` and single draws)."""
    words = np.asarray(jax.device_get(key_words(key)), dtype=np.uint32)
    return np.random.default_rng(np.random.SeedSequence(words.tolist()))
