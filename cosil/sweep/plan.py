"""The plan of a sweep: the grid (:class:`SweepSpec`), validated, and every grid point's run
(:class:`SweepRun`) with its name, run directory and full config."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cosil.coadapt.config import METHODS, CoDesignConfig
from cosil.coadapt.presets import SIZE_PRESETS, make_config
from cosil.envs import ROBOTS
from cosil.runs.files import read_json
from cosil.sweep.engines import ENGINES
from cosil.sweep.rundirs import read_designs, run_dir_state

__all__ = [
    "SweepRun",
    "SweepSpec",
    "available_cores",
    "config_digest",
    "jsonable",
    "parse_seeds",
    "plan_runs",
    "run_name",
]


def available_cores() -> int:
    """The cores this process may run on (its affinity mask, e.g. a Slurm allocation)."""
    return len(os.sched_getaffinity(0))


#: More seeds than any study runs; a typo like 0-100000000000 is refused at once.
MAX_SEEDS = 10_000


def parse_seeds(tokens: Sequence[str | int]) -> list[int]:
    """``["0-3"]`` -> [0, 1, 2, 3]; ``["0", "2", "5-6"]`` or ``["0,2"]`` also work."""
    seeds: dict[int, None] = {}  # ordered, and a membership test in constant time
    for token in tokens:
        for part in str(token).split(","):
            part = part.strip()
            if not part:
                continue
            numbers = _seed_range(part)
            if numbers.start < 0:
                raise ValueError(f"seeds: {numbers.start} is not allowed; seeds are integers >= 0")
            count = numbers.stop - numbers.start  # len() overflows past sys.maxsize
            if len(seeds) + count > MAX_SEEDS:
                raise ValueError(
                    f"seeds: {part!r} is not allowed; a sweep takes at most {MAX_SEEDS} seeds"
                )
            seeds.update(dict.fromkeys(numbers))
    if not seeds:
        raise ValueError("seeds: none given; e.g. --seeds 0-3 or --seeds 0 1 2")
    return list(seeds)


def _seed_range(part: str) -> range:
    """``"5"`` or ``"0-3"`` as a range (a leading minus is a negative seed, not a range)."""
    try:
        if "-" in part[1:]:
            lo, hi = (int(v) for v in part.split("-", 1))
            if hi < lo:
                raise ValueError
            return range(lo, hi + 1)
        return range(int(part), int(part) + 1)
    except ValueError:
        raise ValueError(
            f"seeds: {part!r} is not allowed; give integers >= 0 or ranges like 0-3"
        ) from None


def _unique(values: Sequence[str], field: str, allowed: Sequence[str]) -> list[str]:
    if not values:
        raise ValueError(f"{field}: none given; choose from {list(allowed)}")
    for v in values:
        if v not in allowed:
            raise ValueError(f"{field}: {v!r} is not allowed; choose from {list(allowed)}")
    return list(dict.fromkeys(values))


def jsonable(v: Any) -> Any:
    """``v`` as it reads back from JSON (tuples become lists)."""
    return json.loads(json.dumps(v, default=list))


@dataclasses.dataclass
class SweepSpec:
    """A sweep: the grid, where it lives, and how it is executed. Validated on creation."""

    robots: list[str]
    methods: list[str]
    seeds: list[int]
    out: Path
    preset: str = "paper"
    overrides: dict[str, Any] = dataclasses.field(default_factory=dict)
    engine: str = "local"
    address: str | None = None
    parallel: int | None = None  #: local: workers (default cores / cpus); ray: jobs in flight
    cpus_per_run: int | None = None  #: local default: cores / parallel; ray default: 1
    gpus_per_run: float = 0.0
    retries: int = 2  #: a run that has failed 1 + retries times is not started again

    def __post_init__(self) -> None:
        self.robots = _unique(self.robots, "robots", sorted(ROBOTS))
        self.methods = _unique(self.methods, "methods", METHODS)
        self.seeds = parse_seeds(self.seeds)
        self.out = Path(self.out).resolve()  # absolute: jobs may run on other nodes
        self.overrides = dict(self.overrides)
        if self.preset not in SIZE_PRESETS:
            raise ValueError(
                f"preset: {self.preset!r} is not allowed; choose from {list(SIZE_PRESETS)}"
            )
        if self.engine not in ENGINES:
            raise ValueError(f"engine: {self.engine!r} is not allowed; choose from {list(ENGINES)}")
        if self.address and self.engine != "ray":
            raise ValueError(f"address: {self.address!r} is only allowed with engine ray")
        if self.engine == "ray" and not (self.address or os.environ.get("RAY_ADDRESS")):
            raise ValueError(
                "address: engine ray needs the address of a Ray cluster you started and "
                "secured (--address HEAD_IP:PORT or RAY_ADDRESS); on one machine use engine local"
            )
        for name in ("parallel", "cpus_per_run"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ValueError(f"{name}: {value!r} is not allowed; it must be >= 1")
        if self.gpus_per_run < 0:
            raise ValueError(f"gpus_per_run: {self.gpus_per_run!r} is not allowed; it must be >= 0")
        if self.gpus_per_run and self.engine != "ray":
            raise ValueError(
                f"gpus_per_run: {self.gpus_per_run!r} is only allowed with engine ray (local "
                "workers share this machine's GPU if JAX sees one)"
            )
        if self.retries < 0:
            raise ValueError(f"retries: {self.retries!r} is not allowed; it must be >= 0")
        unknown = {"robot", "method", "seed", "preset"} & set(self.overrides)
        if unknown:
            raise ValueError(f"overrides: {sorted(unknown)} are set by the grid, not overrides")

    @property
    def cache_dir(self) -> str:
        given = self.overrides.get("cache_dir")
        return str(Path(given).resolve() if given else self.out / ".cache")

    def resources(self) -> tuple[int | None, int]:
        """(parallel, cpus per run) after defaults: workers never exceed the cores."""
        cores = available_cores()
        if self.engine == "ray":
            return self.parallel, self.cpus_per_run or 1
        if self.parallel is None and self.cpus_per_run is None:
            return cores, 1
        if self.cpus_per_run is None:
            return self.parallel, max(1, cores // self.parallel)
        if self.parallel is None:
            return max(1, cores // self.cpus_per_run), self.cpus_per_run
        return self.parallel, self.cpus_per_run

    def grid(self) -> dict[str, Any]:
        return {
            "robots": self.robots,
            "methods": self.methods,
            "seeds": self.seeds,
            "preset": self.preset,
            "overrides": jsonable(self.overrides),
        }


@dataclasses.dataclass(frozen=True)
class SweepRun:
    """One grid point: its name, run directory and full config.

    The sweep reads the config's fields only here (``total_designs``, ``total_episodes``);
    elsewhere the config travels whole, as ``to_dict()``.
    """

    robot: str
    method: str
    seed: int
    name: str
    path: Path
    config: CoDesignConfig

    @property
    def group(self) -> str:
        """Runs of one group share what ``prepare_shared`` computes (same robot and seed)."""
        return f"{self.robot}-seed{self.seed}"

    @property
    def total_designs(self) -> int:
        return self.config.schedule.bootstrap_designs + self.config.schedule.designs

    @property
    def total_episodes(self) -> int:
        return self.total_designs * self.config.schedule.episodes_per_design


def run_name(robot: str, method: str, seed: int) -> str:
    return f"{robot}-{method}-seed{seed}"


def config_digest(config: CoDesignConfig) -> str:
    """A short hash of the whole config: preparation done for one is not redone for it."""
    text = json.dumps(jsonable(config.to_dict()), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def plan_runs(spec: SweepSpec) -> list[SweepRun]:
    """Every grid point's config (all validated here, before any work); robot-major order.

    Raises ``ValueError`` if an existing run directory holds another config than the sweep's
    (a changed preset or override), or holds files but is no run directory.
    """
    runs = []
    for robot in spec.robots:
        for method in spec.methods:
            for seed in spec.seeds:
                # cache_dir is a config field: every run of the sweep shares DIR/.cache.
                overrides = {**spec.overrides, "cache_dir": spec.cache_dir}
                config = make_config(robot, method, spec.preset, seed, **overrides)
                name = run_name(robot, method, seed)
                runs.append(SweepRun(robot, method, seed, name, spec.out / name, config))
    for run in runs:
        _check_existing(run)
    return runs


#: Fields that choose many others: named first when a stored config differs.
_NAMING_FIELDS = ("robot", "method", "seed", "preset", "reward_scale")


def _check_existing(run: SweepRun) -> None:
    state = run_dir_state(run.path)
    if state == "foreign":
        raise ValueError(
            f"run {run.name}: {run.path} holds files but no config.json, so it is no cosil run; "
            "move it away or choose another --out"
        )
    config_path = run.path / "config.json"
    if state == "new" or not config_path.is_file():
        return
    # What the summary reads of the run at the end, read now: a damaged table is refused
    # before any work, not after every run has trained.
    read_designs(run.path)
    stored = read_json(config_path)
    if not isinstance(stored, dict):
        raise ValueError(f"run {run.name}: {config_path} holds no JSON object; move it away")
    wanted = jsonable(run.config.to_dict())
    # A field that an older cosil did not write yet counts as the run ran (`cosil resume`
    # continues it so), not at today's default.
    stored = jsonable(CoDesignConfig.as_ran(stored))
    differ = sorted(
        (
            k
            for k in set(stored) | set(wanted)
            if k != "cache_dir" and stored.get(k) != wanted.get(k)
        ),
        key=lambda k: (
            k not in _NAMING_FIELDS,
            k,
        ),  # robot, method, seed, preset first: they explain the rest
    )
    if differ:
        shown = [f"{k}: stored {stored.get(k)!r}, now {wanted.get(k)!r}" for k in differ[:6]]
        more = len(differ) - len(shown)
        detail = "; ".join(shown) + (f"; and {more} more field{'s' * (more != 1)}" if more else "")
        raise ValueError(
            f"run {run.name}: {config_path} differs from this sweep's config ({detail}); rerun "
            "with the same preset and overrides, or choose another --out"
        )
