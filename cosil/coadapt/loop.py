"""Algorithm 1: co-adaptation with self-imitation, one loop for every method.

Per design xi (``episodes_per_design`` episodes E):

1. the individual agent, a copy of the population agent, trains online on the design's buffer C
   (one update per step; the SAIL critic alongside) - lines 4-12;
2. C joins the all-designs buffer P; the population agent makes U_pop updates on P - 13-18;
3. the individual agent is overwritten by the population agent - line 19;
4. the next design maximises Eq. (14) over start states from R0 (PSO by default) - line 21;
5. the demonstrations are re-selected (Sec. 3.6) and the SAIL critic pre-trained - line 22.

The run starts with ``bootstrap_designs`` uniformly random designs trained with plain SAC, and
(for the imitation methods) demonstrations of an expert (Sec. 4.1). The methods differ only in
their config (see :mod:`cosil.coadapt.presets`): Co-Adaptation has omega = omega_opt = 0 and
builds no imitation part at all.
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import jax
import numpy as np
from jax.tree_util import Partial

import cosil
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.expert import expert_demonstrations
from cosil.coadapt.learner import Learner, PopulationQ
from cosil.coadapt.online import OnlineAgent, train_episode, transition_buffer
from cosil.coadapt.shared import make_env
from cosil.design import make_optimiser, uses_random_design
from cosil.design.surrogate import design_objective
from cosil.experiment.score import design_score
from cosil.imitation import Demonstrations


@dataclass
class EpisodeRecord:
    """One row of the per-episode metrics."""

    design_id: int
    episode: int
    env_return: float
    il_return: float | None
    episode_length: int
    unstable: bool
    wall_time: float


@dataclass
class DesignRecord:
    """One finished design: its vector, how it was chosen and its score (Fig. 1)."""

    design_id: int
    design: list[float]
    phase: str  # "bootstrap", "optimised" or "random"
    score: float
    episodes: int
    env_returns: list[float]
    optimiser: dict | None
    wall_time: float


@dataclass
class Hooks:
    """Callbacks for logging, progress and checkpointing; all optional."""

    episode: Callable[[EpisodeRecord], None] | None = None
    #: called with each finished design and the policy parameters trained on it.
    design: Callable[[DesignRecord, Any], None] | None = None
    log: Callable[[str], None] = print
    #: called at every episode boundary; returning True stops the run there (e.g. on SIGTERM).
    boundary: Callable[[CoDesignRun, bool], bool] | None = None


@dataclass
class Progress:
    """Where the run is: enough, with the states, to continue it exactly."""

    design_id: int = 0
    design_episode: int = 0
    episode: int = 0
    phase: str = "bootstrap"
    optimiser: dict | None = None
    design_returns: list[float] = field(default_factory=list)
    #: whether the current design was opened (population trained, design chosen)
    opened: bool = True
    done: bool = False


class CoDesignRun:
    """A co-design run of ``config``; call :meth:`run`."""

    def __init__(self, config: CoDesignConfig, hooks: Hooks | None = None) -> None:
        self.config = config
        self.hooks = hooks or Hooks()
        self.env = self.make_env()
        obs_dim = self.env.observation_space.shape[0]
        act_dim = self.env.action_space.shape[0]
        self.design_dim = self.env.default_design.size
        self.feat_dim = self.env.feature_dim
        self.learner = Learner(config, obs_dim, act_dim, self.design_dim)

        self.rng = np.random.default_rng(config.seed)
        key = jax.random.PRNGKey(config.seed)
        key, k_agent, k_sail, k_individual = jax.random.split(key, 4)
        self.key = key
        self.population = self.learner.init_agent(k_agent)
        self.online = OnlineAgent(
            self.learner.copy_agent(self.population, k_individual),
            self.learner.init_sail(k_sail, self.feat_dim),
        )
        dims = (obs_dim, act_dim, self.feat_dim)
        per_design = config.episodes_per_design * config.max_episode_steps
        self.current = transition_buffer(max(per_design, config.batch_size), *dims)
        self.everything = transition_buffer(config.buffer_capacity, *dims)
        self.p_rows = 0  # rows ever added to P (it is a ring buffer)
        total_episodes = (config.bootstrap_designs + config.designs) * config.episodes_per_design
        self.start_obs = np.zeros((total_episodes, obs_dim), np.float32)  # R0
        self.demos: Demonstrations | None = None
        self.demo_replacements = 0  # demonstrations replaced by own episodes so far
        self.expert: dict | None = None
        self.recent: deque = deque(maxlen=config.demo_candidates)
        self.progress = Progress(phase="bootstrap" if config.bootstrap_designs else "random")
        self.designs: list[DesignRecord] = []
        self.design = self.env.design_space.low + self.rng.random(self.design_dim) * (
            self.env.design_space.high - self.env.design_space.low
        )
        self.env.reset(seed=config.seed, options={"design": self.design})

    def make_env(self) -> cosil.envs.CoDesignEnv:
        return make_env(self.config)

    @property
    def total_designs(self) -> int:
        return self.config.bootstrap_designs + self.config.designs

    # ------------------------------------------------------------------------------ run
    def run(self) -> list[DesignRecord]:
        """Run (or continue) until every design is done or a boundary hook says stop."""
        config, log = self.config, self.hooks.log
        if self.learner.use_il and self.demos is None:
            self.demos, self.expert = expert_demonstrations(
                config, self.learner, self.make_env, log
            )
        p = self.progress
        while not p.done:
            if not p.opened:
                self._open_design()
                if self._at_boundary(design_end=True):
                    return self.designs
            if self._at_boundary(design_end=False):
                return self.designs
            self._episode()
            if p.design_episode == config.episodes_per_design:
                self._close_design()
                if self._at_boundary(design_end=True):
                    return self.designs
        return self.designs

    def _at_boundary(self, design_end: bool) -> bool:
        return bool(self.hooks.boundary and self.hooks.boundary(self, design_end))

    def _episode(self) -> None:
        config, p = self.config, self.progress
        bootstrap = p.design_id < config.bootstrap_designs
        imitate = self.learner.use_il and not bootstrap and config.omega > 0
        self.key, episode_key = jax.random.split(self.key)
        episode = train_episode(
            self.env,
            self.learner,
            self.online,
            self.current,
            self.everything,
            self.demos,
            self.rng,
            episode_key,
            imitate=imitate,
        )
        self.start_obs[p.episode] = episode.start_obs
        il_return = None
        if self.learner.use_il and not bootstrap:  # bootstrap designs are the same for all
            il_return = self.learner.episode_imitation_return(
                self.online.sail, self.demos, episode.features, self.rng
            )
        record = EpisodeRecord(
            design_id=p.design_id,
            episode=p.episode,
            env_return=episode.env_return,
            il_return=il_return,
            episode_length=episode.length,
            unstable=episode.unstable,
            wall_time=time.time(),
        )
        p.design_returns.append(episode.env_return)
        p.episode += 1
        p.design_episode += 1
        self.recent.append((episode.features, episode.env_return))
        if self._demo_update_due():
            self._update_demos()
        if self.hooks.episode:
            self.hooks.episode(record)

    def _demo_update_due(self) -> bool:
        c, e = self.config, self.progress.design_episode
        if self.progress.design_id < c.bootstrap_designs:
            return False
        return bool(c.update_demos and c.demo_update_every and e % c.demo_update_every == 0)

    def _update_demos(self) -> int:
        """Sec. 3.6: the worst demonstrations give way to better recent episodes."""
        features = [f for f, _ in self.recent if len(f) >= 2]
        returns = [r for f, r in self.recent if len(f) >= 2]
        if not features:
            return 0
        replaced = self.demos.update(features, returns, self.config.demo_update_fraction)
        self.demo_replacements += replaced
        self.recent.clear()  # each episode is a candidate once (else D fills with copies)
        return replaced

    def _close_design(self) -> None:
        """The design's episodes are done: record it; P <- C (line 13); C <- {} (line 23)."""
        config, p, log = self.config, self.progress, self.hooks.log
        record = DesignRecord(
            design_id=p.design_id,
            design=self.design.tolist(),
            phase=p.phase,
            score=design_score(p.design_returns, config.score_top_fraction),
            episodes=len(p.design_returns),
            env_returns=list(p.design_returns),
            optimiser=p.optimiser,
            wall_time=time.time(),
        )
        self.everything.add_batch(
            {k: a[: len(self.current)] for k, a in self.current.arrays.items()}
        )
        self.p_rows += len(self.current)
        self.current.ptr = self.current.size = 0
        self.designs.append(record)
        log(
            f"design {p.design_id} ({p.phase}) {np.round(self.design, 3).tolist()}: "
            f"score {record.score:.1f} over {record.episodes} episodes"
        )
        if self.hooks.design:
            self.hooks.design(record, self.online.agent.policy)
        p.design_id += 1
        p.design_episode = 0
        p.design_returns = []
        p.opened = False
        p.done = p.design_id >= self.total_designs

    def _open_design(self) -> None:
        """Lines 14-22 before the next design: the demonstrations re-selected (line 22) and
        the SAIL critic pre-trained on P against them (Table 3), U_pop population updates on
        P given that r^IL (lines 14-18), the individual agent <- population agent (line 19)
        and the next design chosen (line 21, Eq. 14).

        The critic is pre-trained *before* the population updates so that Q_IL^pop learns the
        reward the individual agent will go on using; otherwise the first imitating design's
        population updates would use an untrained critic (the bootstrap designs never train
        it). Bootstrap designs use plain SAC only, so they are the same for every method (and
        can be shared between runs)."""
        config, p = self.config, self.progress
        imitate = self.learner.use_il and p.design_id >= config.bootstrap_designs
        if imitate:
            if config.update_demos:
                self._update_demos()
            self.online.sail, _ = self.learner.sail_pretrain(
                self.online.sail, self.demos, self.rng, self.everything
            )
        n_pop = config.pop_updates or self.online.updates
        if n_pop > 0 and len(self.everything) >= config.batch_size:
            self.population, _ = self.learner.population_updates(
                self.population, self.online.sail, self.demos, self.rng, n_pop,
                self.everything, imitate=imitate,
            )  # fmt: skip
        self.key, k_individual = jax.random.split(self.key)
        self.online.agent = self.learner.copy_agent(self.population, k_individual)
        self.online.updates = 0
        self.online.since_update = 0
        self.recent.clear()
        self.design, p.phase, p.optimiser = self._next_design()
        self.env.set_design(self.design)
        p.opened = True

    # ----------------------------------------------------------------------- Eq. (14)
    def _next_design(self) -> tuple[np.ndarray, str, dict | None]:
        config, p = self.config, self.progress
        low, high = self.env.design_space.low, self.env.design_space.high
        optimised_index = p.design_id - config.bootstrap_designs
        if optimised_index < 0 or uses_random_design(optimised_index, config.alternate_random):
            phase = "bootstrap" if optimised_index < 0 else "random"
            return low + self.rng.random(self.design_dim) * (high - low), phase, None
        return self.optimise_design()

    def surrogate(self) -> Any:
        """Eq. (14) over start states s0 ~ R0 for the population agent: f(designs) -> [n]."""
        config = self.config
        seen = self.progress.episode
        # Always start_states rows (with replacement while R0 is smaller): one compiled shape.
        idx = self.rng.choice(seen, size=config.start_states, replace=seen < config.start_states)
        start_obs = self.start_obs[np.sort(idx)]
        q_fn = Partial(PopulationQ(self.learner.sac), self.population)
        obs_dim = start_obs.shape[1]
        return design_objective(
            q_fn, start_obs, (obs_dim - self.design_dim, obs_dim), config.omega_opt
        )

    def optimise_design(self, objective: Any = None) -> tuple[np.ndarray, str, dict]:
        """Line 21: the design maximising ``objective`` (default: a fresh Eq. 14 surrogate)."""
        config = self.config
        if config.optimiser == "pso":
            optimiser = make_optimiser(
                "pso",
                n_particles=config.pso_particles,
                iterations=config.pso_iterations,
                c1=config.pso_c1,
                c2=config.pso_c2,
                w=config.pso_w,
            )
        elif config.optimiser == "random":
            optimiser = make_optimiser("random", n_samples=config.random_samples)
        else:
            optimiser = make_optimiser("cmaes", iterations=config.pso_iterations)
        key = jax.random.PRNGKey(int(self.rng.integers(0, 2**31 - 1)))
        objective = self.surrogate() if objective is None else objective
        low, high = self.env.design_space.low, self.env.design_space.high
        result = optimiser.optimise(objective, low, high, key)
        summary = {
            "name": config.optimiser,
            "value": float(result.best_value),
            "evaluations": int(result.evaluations),
            "seconds": float(result.wall_s),
        }
        # The optimisers work in float32: clip so a design on a bound stays inside it.
        return np.clip(np.asarray(result.best_design, np.float64), low, high), "optimised", summary

    # ------------------------------------------------------------------ checkpoint state
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly from this episode boundary, except the rows
        of P (the caller stores those incrementally; see ``p_rows``)."""
        p = self.progress
        demos = None
        if self.demos is not None:
            demos = {"episodes": list(self.demos.episodes), "returns": self.demos.returns}
        return {
            "population": _leaves(self.population),
            "individual": _leaves(self.online.agent),
            "sail": None if self.online.sail is None else _leaves(self.online.sail),
            "online": [self.online.since_update, self.online.updates, self.online.steps],
            "key": np.asarray(self.key),
            "rng": self.rng.bit_generator.state,
            "env_rng": self.env.np_random.bit_generator.state,
            "design": np.asarray(self.design),
            "current": {k: a[: len(self.current)] for k, a in self.current.arrays.items()},
            "p_rows": self.p_rows,
            "start_obs": self.start_obs[: p.episode],
            "demos": demos,
            "expert": self.expert,
            "recent": [[f, r] for f, r in self.recent],
            "demo_replacements": self.demo_replacements,
            "progress": dataclasses.asdict(p),
            "designs": [dataclasses.asdict(d) for d in self.designs],
        }

    def load_state_dict(
        self, state: dict[str, Any], p_rows: dict[str, np.ndarray], bootstrap: bool = False
    ) -> None:
        """Continue from ``state_dict()``; ``p_rows`` holds P's last ``capacity`` rows.

        ``bootstrap``: ``state`` is a shared bootstrap (a plain-SAC run stopped after its
        bootstrap designs): it gives the agents' policy and RL critics; this run keeps its own
        untouched imitation parts, exactly what it would have had after the same bootstrap."""
        if bootstrap:
            template = self.learner.init_expert(jax.random.PRNGKey(0))
            self.population = _with_rl(self.population, _restore(template, state["population"]))
            self.online.agent = _with_rl(self.online.agent, _restore(template, state["individual"]))
        else:
            self.population = _restore(self.population, state["population"])
            self.online.agent = _restore(self.online.agent, state["individual"])
            if state["sail"] is not None:
                self.online.sail = _restore(self.online.sail, state["sail"])
        self.online.since_update, self.online.updates, self.online.steps = state["online"]
        self.key = jax.numpy.asarray(state["key"])
        self.rng.bit_generator.state = state["rng"]
        self.design = np.asarray(state["design"], np.float64)
        self.env.set_design(self.design)
        self.env.np_random.bit_generator.state = state["env_rng"]
        n = len(next(iter(state["current"].values())))
        for k, a in state["current"].items():
            self.current.arrays[k][:n] = a
        self.current.ptr = self.current.size = n
        self.p_rows = int(state["p_rows"])
        cap = self.everything.capacity
        kept = len(next(iter(p_rows.values()))) if p_rows else 0
        idx = np.arange(self.p_rows - kept, self.p_rows) % cap
        for k, a in p_rows.items():
            self.everything.arrays[k][idx] = a
        self.everything.ptr, self.everything.size = self.p_rows % cap, min(self.p_rows, cap)
        self.start_obs[: len(state["start_obs"])] = state["start_obs"]
        if not bootstrap:
            if state["demos"] is not None:
                self.demos = Demonstrations(state["demos"]["episodes"], state["demos"]["returns"])
            self.expert = state["expert"]
            self.demo_replacements = int(state["demo_replacements"])
        self.recent.clear()
        self.recent.extend((f, r) for f, r in state["recent"])
        self.progress = Progress(**state["progress"])
        if bootstrap:  # the bootstrap run ended there; this run goes on to its own designs
            self.progress.done = self.progress.design_id >= self.total_designs
        self.designs = [DesignRecord(**d) for d in state["designs"]]


def _with_rl(own: Any, rl: Any) -> Any:
    """``own`` with the policy, RL critics and shared counters of the RL-only state ``rl``."""
    return own.replace(
        policy=rl.policy,
        policy_opt=rl.policy_opt,
        critic={**own.critic, "rl": rl.critic["rl"]},
        target={**own.target, "rl": rl.target["rl"]},
        critic_opt={**own.critic_opt, "rl": rl.critic_opt["rl"]},
        log_alpha=rl.log_alpha,
        alpha_opt=rl.alpha_opt,
        norm={**own.norm, "rl": rl.norm["rl"]},
        rng=rl.rng,
        step=rl.step,
    )


def _leaves(tree: Any) -> list[np.ndarray]:
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(tree)]


def _restore(template: Any, leaves: list[np.ndarray]) -> Any:
    """``template``'s structure with the saved leaves (checked leaf by leaf)."""
    old, treedef = jax.tree_util.tree_flatten(template)
    if len(old) != len(leaves) or any(
        np.shape(a) != np.shape(b) or np.asarray(a).dtype != np.asarray(b).dtype
        for a, b in zip(old, leaves, strict=True)
    ):
        raise ValueError("the checkpoint's networks do not match this config's shapes")
    return jax.tree_util.tree_unflatten(treedef, [jax.numpy.array(x, copy=True) for x in leaves])
