"""This machine's float32 matmul peak, the yardstick of the speed benchmarks, and the device
every benchmark reports (:func:`device_info`).

Only JAX and NumPy are imported, so a peer's environment without cosil can use it too
(``peer_sbx.py``).
"""

from __future__ import annotations

import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np


def device_info() -> dict[str, str]:
    """Where the figures were taken: ``{"device": "gpu:NVIDIA H100 80GB HBM3", "jax": ...}``."""
    dev = jax.devices()[0]
    return {"device": f"{dev.platform}:{dev.device_kind}", "jax": jax.__version__}


def matmul_peak(n: int = 256, chain: int = 200, repeats: int = 7) -> float:
    """Median GFLOP/s of a chain of n x n matmuls inside one compiled call."""
    a = jnp.asarray(np.linalg.qr(np.random.default_rng(0).normal(size=(n, n)))[0], jnp.float32)

    @jax.jit
    def f(a, c):
        return jax.lax.fori_loop(0, chain, lambda i, c: a @ c, c)

    c = jnp.eye(n, dtype=jnp.float32)
    f(a, c).block_until_ready()
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        f(a, c).block_until_ready()
        rates.append(chain * 2 * n**3 / (time.perf_counter() - t) / 1e9)
    return statistics.median(rates)
