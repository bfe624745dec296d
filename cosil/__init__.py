"""cosil: co-design of robot bodies and behaviour with self-imitation learning (CoSIL)."""

from cosil import envs as envs  # registers the cosil/* Gymnasium environments

__version__ = "0.1.0"
