import os
import sys
import warnings

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "examples"))
# The stock Gymnasium HalfCheetah asset uses a deprecated compiler attribute (tests compare
# against it); cosil itself applies the total mass on the compiled model instead.
warnings.filterwarnings("ignore", message=".*settotalmass.*")
