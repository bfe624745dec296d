import os
import shutil
import sys
import tempfile
import warnings
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
# One persistent XLA compilation cache for the session, never the user's own: the subprocesses
# of the tests (trainings killed and resumed, sweeps) and pytest-xdist's workers load what an
# earlier process compiled instead of compiling it again. An xdist worker inherits the
# controller's; only the process that made it removes it. Every compilation is kept (a smoke
# run compiles ~90 functions, most under a second: together they are most of its cost).
_OWN_CACHE = "PYTEST_XDIST_WORKER" not in os.environ
if _OWN_CACHE:
    os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="cosil-jax-cache-")
os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
# XLA's CPU backend set to compile fast, for this session and its subprocesses only: compiling
# is most of the suite's CPU time. Without LLVM optimisation (O0) and with XLA's older loop
# emitters instead of its fusion emitters, a smoke training's compilations take about a quarter
# of their default time (the code made runs slower; the suite gains, see docs/benchmarks.md,
# "The test suite's time"). The tests compare runs with each other (kill/resume, scan == loop,
# fused == separate), all compiled the same way, or with tolerances; nothing here measures speed.
# A flag the user's own XLA_FLAGS names is left as the user set it.
SUITE_XLA_FLAGS = {
    "--xla_backend_optimization_level": "0",
    "--xla_cpu_use_fusion_emitters": "false",
}
_flags = os.environ.get("XLA_FLAGS", "")
for _name, _value in SUITE_XLA_FLAGS.items():
    if _name not in _flags:
        _flags = f"{_flags} {_name}={_value}"
os.environ["XLA_FLAGS"] = _flags.strip()
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "examples"))
# The stock Gymnasium HalfCheetah asset uses a deprecated compiler attribute (tests compare
# against it); cosil itself applies the total mass on the compiled model instead.
warnings.filterwarnings("ignore", message=".*settotalmass.*")


def pytest_unconfigure(config) -> None:
    if _OWN_CACHE:
        shutil.rmtree(os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)


def pytest_collection_modifyitems(config, items) -> None:
    """Modules with ``slow`` tests first, the rest in their order: under pytest-xdist (``make
    test``: whole modules per worker, in this order) the long ones start at once and the short
    ones fill in around them, so the workers end together."""
    slow = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.path not in slow)


@pytest.fixture
def hostile_writer(monkeypatch):
    """Let ``save_tree`` write arrays cosil itself refuses to save (strings, dates, void), as a
    file from elsewhere could hold them: the probes check that loading refuses them."""
    import cosil.runs.tree

    monkeypatch.setattr(cosil.runs.tree, "_check_dtype", lambda dtype, where: None)


@pytest.fixture(scope="module")
def fabricated(tmp_path_factory) -> Path:
    """A small fabricated CoSIL run (no training), once per module that asks for it."""
    from test_report import fabricate_run

    return fabricate_run(tmp_path_factory.mktemp("fab") / "run", "cosil", 0, 2)


@pytest.fixture
def run(fabricated: Path, tmp_path: Path) -> Path:
    """A copy of ``fabricated`` (without its lock file) to damage; a module
    with runs of its own defines its own ``run``."""
    shutil.copytree(fabricated, tmp_path / "run", ignore=shutil.ignore_patterns(".lock"))
    return tmp_path / "run"
