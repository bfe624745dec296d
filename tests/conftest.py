import os
import sys
import tempfile
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")
# One persistent XLA compilation cache for the session (subprocesses included): the smoke runs
# of a test reuse what an earlier one compiled instead of compiling it again.
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", tempfile.mkdtemp(prefix="cosil-jax-cache-"))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "examples"))
# The stock Gymnasium HalfCheetah asset uses a deprecated compiler attribute (tests compare
# against it); cosil itself applies the total mass on the compiled model instead.
warnings.filterwarnings("ignore", message=".*settotalmass.*")
