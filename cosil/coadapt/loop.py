"""Algorithm 1: co-adaptation with self-imitation, one loop for every method.

Per design xi (``episodes_per_design`` episodes E), in the order the code runs:

1. the individual agent trains online on the design's buffer C (one update per step; the SAIL
   critic, r^IL, alongside) - lines 4-12; as in the authors' code, the demonstrations are also
   re-selected every ``demo_update_every`` episodes;
2. C joins the all-designs buffer P - line 13. Then, before the next design (``_open_design``):
   a. the demonstrations D are re-selected (Sec. 3.6) - line 22;
   b. the SAIL critic is pre-trained on P against D (Table 3; not in the listing);
   c. the population agent makes U_pop updates on P given that r^IL - lines 14-18;
   d. the individual agent is overwritten by the population agent - line 19;
   e. the next design maximises Eq. (14) over its own start states (PSO by default) - line 21.

Why a and b come first, where the listing re-selects D after the design choice: the
population's Q_IL must learn the imitation reward the individual agent will go on using, so the
critic that defines it is re-trained before the population updates. In the listing's order the
first imitating design's population updates would use an untrained critic (the bootstrap
designs never train it), and each later design's the critic of the design before.

The run starts with ``bootstrap_designs`` uniformly random designs trained with plain SAC, and
(for the imitation methods) demonstrations of an expert (Sec. 4.1). The methods differ only in
their config (see :mod:`cosil.coadapt.presets`): Co-Adaptation has omega = omega_opt = 0 and
builds no imitation part at all.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import numpy as np
from jax.tree_util import Partial

import cosil
from cosil.agents import init_normalizer
from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.diagnostics import PRETRAIN_KEYS, UPDATE_KEYS, demo_stats, last_values
from cosil.coadapt.expert import train_expert
from cosil.coadapt.learner import Learner, PopulationQ, make_env
from cosil.coadapt.online import OnlineAgent, train_episode, transition_buffer
from cosil.coadapt.records import DesignRecord, EpisodeRecord, PhaseTimes, Progress
from cosil.coadapt.score import design_score
from cosil.design import uses_random_design
from cosil.design.registry import optimiser_from_config
from cosil.design.surrogate import design_objective, surrogate_rank_corr, surrogate_split
from cosil.imitation import Demonstrations

#: The design search's random stream is ``default_rng([seed, DESIGN_STREAM])`` (since cosil 0.7;
#: before, the design search drew from the learning stream ``default_rng(seed)``).
DESIGN_STREAM = 1


@dataclass
class Hooks:
    """Callbacks for logging, progress and checkpointing; all optional."""

    episode: Callable[[EpisodeRecord], None] | None = None
    #: called with each finished design and the policy parameters trained on it.
    design: Callable[[DesignRecord, Any], None] | None = None
    log: Callable[[str], None] = print
    #: called at every episode boundary; returning True stops the run there (e.g. on SIGTERM).
    boundary: Callable[[CoDesignRun, bool], bool] | None = None
    #: gives the expert demonstrations D^E and the expert's description (e.g. from a cache);
    #: default: train the expert in this process.
    expert: Callable[[], tuple[Demonstrations, dict]] | None = None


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

        self.rng = np.random.default_rng(config.seed)  # learning: batches, SAIL, episodes
        # The design search's draws (random designs, the optimiser's key, its start states)
        # from a stream of their own: a setting that changes training (a reward scale, alpha)
        # leaves a seed's random designs as they were, so such runs are paired on one body.
        self.design_rng = np.random.default_rng([config.seed, DESIGN_STREAM])
        key = jax.random.PRNGKey(config.seed)
        key, k_agent, k_sail, k_individual = jax.random.split(key, 4)
        self.key = key
        self.population = self.learner.init_agent(k_agent)
        self.individual = OnlineAgent(
            self.learner.copy_agent(self.population, k_individual),
            self.learner.init_sail(k_sail, self.feat_dim),
        )
        dims = (obs_dim, act_dim, self.feat_dim)
        schedule = config.schedule
        per_design = schedule.episodes_per_design * schedule.max_episode_steps
        # this design's transitions (an episode staged at a time; see DeviceReplay)
        self.C = transition_buffer(
            max(per_design, config.sac.batch_size), *dims, schedule.max_episode_steps
        )
        self.P = transition_buffer(schedule.buffer_capacity, *dims)  # all designs' transitions
        self.p_rows = 0  # rows ever added to P (it is a ring buffer)
        total_episodes = self.total_designs * schedule.episodes_per_design
        self.start_obs = np.zeros((total_episodes, obs_dim), np.float32)  # R0
        self.D: Demonstrations | None = None  # the demonstrations (Sec. 3.6)
        self.demo_replacements = 0  # demonstrations replaced by own episodes so far
        # the last population updates' and SAIL pre-training's metrics (diagnostics)
        self.design_diagnostics: dict[str, float | None] = {}
        self.expert: dict | None = None
        self._start_rule: Any = None  # the robot's start-state rule (Eq. 14), once needed
        self.recent: deque = deque(maxlen=config.imitation.demo_candidates)
        self.progress = Progress(phase="bootstrap" if schedule.bootstrap_designs else "random")
        self.designs: list[DesignRecord] = []
        self.design = self.env.design_space.low + self.design_rng.random(self.design_dim) * (
            self.env.design_space.high - self.env.design_space.low
        )
        self.env.reset(seed=config.seed, options={"design": self.design})

    def make_env(self) -> cosil.envs.CoDesignEnv:
        return make_env(self.config)

    @property
    def total_designs(self) -> int:
        return self.config.schedule.bootstrap_designs + self.config.schedule.designs

    # ------------------------------------------------------------------------------ run
    def run(self) -> list[DesignRecord]:
        """Run (or continue) until every design is done or a boundary hook says stop."""
        config, log = self.config, self.hooks.log
        if self.learner.use_il and self.D is None:
            if self.hooks.expert is not None:
                self.D, self.expert = self.hooks.expert()
            else:
                self.D, self.expert = train_expert(config, self.learner, self.make_env(), log)
        p = self.progress
        while not p.done:
            if not p.opened:
                self._open_design()
                if self._at_boundary(design_end=True):
                    return self.designs
            if self._at_boundary(design_end=False):
                return self.designs
            self._episode()
            if p.design_episode == config.schedule.episodes_per_design:
                self._close_design()
                if self._at_boundary(design_end=True):
                    return self.designs
        return self.designs

    def _at_boundary(self, design_end: bool) -> bool:
        return bool(self.hooks.boundary and self.hooks.boundary(self, design_end))

    def _episode(self) -> None:
        config, p = self.config, self.progress
        bootstrap = p.design_id < config.schedule.bootstrap_designs
        imitate = self.learner.use_il and not bootstrap and config.sac.omega > 0
        self.key, episode_key = jax.random.split(self.key)
        episode = train_episode(
            self.env,
            self.learner,
            self.individual,
            self.C,
            self.P,
            self.D,
            self.rng,
            episode_key,
            imitate=imitate,
        )
        self.start_obs[p.episode] = episode.start_obs
        il_return = None
        if self.learner.use_il and not bootstrap:  # bootstrap designs are the same for all
            il_return = self.learner.episode_imitation_return(
                self.individual.sail, self.D, episode.features, self.rng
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
        replaced = self._update_demos() if self._demo_update_due() else 0
        # Bootstrap designs are plain SAC and the same for every method (and may be adopted
        # from a shared run that has no D): no demonstration columns there.
        demos = None if bootstrap or self.D is None else self.D.returns
        record.diagnostics = (
            episode.diagnostics
            | self.design_diagnostics
            | demo_stats(demos, replaced, self.demo_replacements)
        )
        if self.hooks.episode:
            self.hooks.episode(record)

    def _demo_update_due(self) -> bool:
        c, e = self.config.imitation, self.progress.design_episode
        if self.progress.design_id < self.config.schedule.bootstrap_designs:
            return False
        return bool(c.update_demos and c.demo_update_every and e % c.demo_update_every == 0)

    def _update_demos(self) -> int:
        """Sec. 3.6: the worst demonstrations give way to better recent episodes."""
        features = [f for f, _ in self.recent if len(f) >= 2]
        returns = [r for f, r in self.recent if len(f) >= 2]
        if not features:
            return 0
        replaced = self.D.update(features, returns, self.config.imitation.demo_update_fraction)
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
            score=design_score(p.design_returns, config.bookkeeping.score_top_fraction),
            episodes=len(p.design_returns),
            env_returns=list(p.design_returns),
            optimiser=p.optimiser,
            wall_time=time.time(),
            surrogate=p.surrogate,
        )
        self.P.add_rows(self.C.arrays, len(self.C))  # on the device
        self.p_rows += len(self.C)
        self.C.clear()
        self.designs.append(record)
        log(
            f"design {p.design_id} ({p.phase}) {np.round(self.design, 3).tolist()}: "
            f"score {record.score:.1f} over {record.episodes} episode{'s' * (record.episodes != 1)}"
        )
        if self.hooks.design:
            self.hooks.design(record, self.individual.agent.policy)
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
        can be shared between runs). The steps and their durations are logged: a run shows
        nothing else here, for minutes at the paper's sizes."""
        p = self.progress
        phases = PhaseTimes()
        if p.design_id > 0:
            self.hooks.log(f"design {p.design_id}: preparing (population updates, design choice)")
        self._train_between_designs(phases)
        self.key, k_individual = jax.random.split(self.key)
        self.individual.agent = self.learner.copy_agent(self.population, k_individual)
        self.individual.updates = 0
        self.individual.since_update = 0
        self.recent.clear()
        self.design, p.phase, p.optimiser, p.surrogate = self._next_design()
        rank = (p.surrogate or {}).get("surrogate_rank_corr")
        self.design_diagnostics["surrogate_rank_corr"] = rank
        if p.optimiser and "evaluations" in p.optimiser:
            phases.done(
                f"{p.optimiser['name']} chose it ({p.optimiser['evaluations']} evaluations)"
            )
        self.env.set_design(self.design)
        p.opened = True
        if phases.parts:
            self.hooks.log(f"design {p.design_id} ({p.phase}): {phases}")

    def _train_between_designs(self, phases: PhaseTimes) -> None:
        """Lines 14-18 and 22: demonstrations, SAIL pre-training, population updates."""
        config = self.config
        imitate = (
            self.learner.use_il and self.progress.design_id >= config.schedule.bootstrap_designs
        )
        self.design_diagnostics = {}
        if imitate:
            if config.imitation.update_demos:
                phases.done(f"demonstrations updated ({self._update_demos()} replaced)")
            self.individual.sail, m = self.learner.sail_pretrain(
                self.individual.sail, self.D, self.rng, self.P
            )
            self.design_diagnostics |= last_values(m, PRETRAIN_KEYS, "pretrain_")  # waits
            phases.done(f"SAIL critic pre-trained ({config.sail.pretrain_updates} updates)")
            if config.imitation.reset_il_norm:  # the critic changed: its old scale is stale
                norm = dict(self.population.norm, il=init_normalizer())
                self.population = self.population.replace(norm=norm)
        n_pop = config.schedule.pop_updates or self.individual.updates
        if n_pop > 0 and len(self.P) >= config.sac.batch_size:
            self.population, m = self.learner.population_updates(
                self.population, self.individual.sail, self.D, self.rng, n_pop,
                self.P, imitate=imitate,
            )  # fmt: skip
            self.design_diagnostics |= last_values(m, UPDATE_KEYS, "pop_")  # waits for them
            phases.done(f"{n_pop} population updates")

    # ----------------------------------------------------------------------- Eq. (14)
    def _next_design(self) -> tuple[np.ndarray, str, dict | None, dict | None]:
        config, p = self.config, self.progress
        low, high = self.env.design_space.low, self.env.design_space.high
        optimised_index = p.design_id - config.schedule.bootstrap_designs
        alternate = config.design.alternate_random
        if optimised_index >= 0 and config.design.sequence:  # replayed, not chosen
            design = np.asarray(config.design.sequence[optimised_index], np.float64)
            return design, "replayed", {"name": "sequence", "index": optimised_index}, None
        if optimised_index < 0 or uses_random_design(optimised_index, alternate):
            phase = "bootstrap" if optimised_index < 0 else "random"
            return low + self.design_rng.random(self.design_dim) * (high - low), phase, None, None
        return self.optimise_design()

    def surrogate(self) -> Any:
        """Eq. (14) for the population agent, f(designs) -> [n], over ``start_states`` start
        states chosen by ``surrogate_states`` (see :class:`~cosil.coadapt.config.DesignConfig`)."""
        settings = self.config.design
        q_fn = Partial(PopulationQ(self.learner.sac), self.population)
        obs_dim = self.env.observation_space.shape[0]
        rule = None
        if settings.surrogate_states == "candidate":
            if self._start_rule is None:  # built once, on a spare env (it recompiles models)
                self._start_rule = self.make_env().start_obs_rule()
            rule = self._start_rule
        if settings.surrogate_states == "replay":  # the authors': random states of P
            n = len(self.P)
            idx = self.design_rng.choice(
                n, size=settings.start_states, replace=n < settings.start_states
            )
            start_obs = self.P.arrays["obs"][np.sort(idx)]
        else:  # R0; always start_states rows (with replacement while R0 is smaller)
            seen = self.progress.episode
            idx = self.design_rng.choice(
                seen, size=settings.start_states, replace=seen < settings.start_states
            )
            start_obs = self.start_obs[np.sort(idx)]
        design_slice = (obs_dim - self.design_dim, obs_dim)
        return design_objective(q_fn, start_obs, design_slice, settings.omega_opt, rule=rule)

    def optimise_design(self, objective: Any = None) -> tuple[np.ndarray, str, dict, dict | None]:
        """Line 21: the design maximising ``objective`` (default: a fresh Eq. 14 surrogate);
        with the default, also Eq. 14 at the design split into its terms (else None)."""
        settings = self.config.design
        optimiser = optimiser_from_config(settings.chosen)
        key = jax.random.PRNGKey(int(self.design_rng.integers(0, 2**31 - 1)))
        eq14 = self.surrogate() if objective is None else None
        low, high = self.env.design_space.low, self.env.design_space.high
        result = optimiser.optimise(eq14 if objective is None else objective, low, high, key)
        summary = {
            "name": settings.optimiser,
            "value": float(result.best_value),
            "evaluations": int(result.evaluations),
            "seconds": float(result.wall_s),
        }
        # The optimisers work in float32: clip so a design on a bound stays inside it.
        design = np.clip(np.asarray(result.best_design, np.float64), low, high)
        split = None
        if eq14 is not None:  # the surrogate's terms, and its ranking of the designs so far
            split = surrogate_split(eq14, design, result.final_positions)
            trained = np.asarray([r.design for r in self.designs], np.float64)
            scores = np.asarray([r.score for r in self.designs], np.float64)
            split |= surrogate_rank_corr(eq14, trained.reshape(-1, self.design_dim), scores)
        return design, "optimised", summary, split
