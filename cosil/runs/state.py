"""A co-design run's state as a tree of arrays and plain values, and back.

:func:`run_state` holds everything needed to continue a :class:`CoDesignRun` exactly from an
episode boundary, except the rows of P (stored incrementally by the session, see ``p_rows``);
:func:`restore_run` puts it back, or adopts a shared bootstrap run's state.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import numpy as np

from cosil.agents.transfer import device_copies, to_device
from cosil.coadapt.loop import CoDesignRun, DesignRecord, Progress
from cosil.imitation import Demonstrations
from cosil.runs.checkpoint import generator_from_state


def run_state(run: CoDesignRun) -> dict[str, Any]:
    """Everything needed to continue exactly from this episode boundary, except the rows
    of P (the caller stores those incrementally; see ``p_rows``)."""
    if run.C.staged:
        raise RuntimeError("run_state is taken at episode boundaries, after C's rows are flushed")
    p = run.progress
    demos = None
    if run.D is not None:
        demos = {"episodes": list(run.D.episodes), "returns": run.D.returns}
    return {
        "population": _leaves(run.population),
        "individual": _leaves(run.individual.agent),
        "sail": None if run.individual.sail is None else _leaves(run.individual.sail),
        "online": [run.individual.since_update, run.individual.updates, run.individual.steps],
        "key": np.asarray(run.key),
        "rng": run.rng.bit_generator.state,
        # null: one stream for learning and design search, as a run of cosil 0.6 continues
        "design_rng": None if run.design_rng is run.rng else run.design_rng.bit_generator.state,
        "env_rng": run.env.np_random.bit_generator.state,
        "design": np.asarray(run.design),
        "current": run.C.rows(0, len(run.C)),  # at an episode boundary: nothing is staged
        "p_rows": run.p_rows,
        "start_obs": run.start_obs[: p.episode],
        "demos": demos,
        "expert": run.expert,
        "recent": [[f, r] for f, r in run.recent],
        "demo_replacements": run.demo_replacements,
        "design_diagnostics": dict(run.design_diagnostics),
        "progress": dataclasses.asdict(p),
        "designs": [dataclasses.asdict(d) for d in run.designs],
    }


def restore_run(
    run: CoDesignRun, state: dict[str, Any], p_rows: dict[str, np.ndarray], bootstrap: bool = False
) -> None:
    """Continue from ``run_state(...)``; ``p_rows`` holds P's last ``capacity`` rows.

    ``bootstrap``: ``state`` is a shared bootstrap (a plain-SAC run stopped after its
    bootstrap designs): it gives the agents' policy and RL critics; this run keeps its own
    untouched imitation parts, exactly what it would have had after the same bootstrap."""
    if bootstrap:
        template = run.learner.init_expert(jax.random.PRNGKey(0))
        run.population = _with_rl(run.population, _restore(template, state["population"]))
        individual = _restore(template, state["individual"])
        run.individual.agent = _with_rl(run.individual.agent, individual)
    else:
        run.population = _restore(run.population, state["population"])
        run.individual.agent = _restore(run.individual.agent, state["individual"])
        if state["sail"] is not None:
            run.individual.sail = _restore(run.individual.sail, state["sail"])
    run.individual.since_update, run.individual.updates, run.individual.steps = state["online"]
    run.key = to_device(state["key"])
    run.rng.bit_generator.state = state["rng"]
    saved = state.get("design_rng")  # a checkpoint of cosil 0.6 has none: its one stream goes on
    run.design_rng = run.rng if saved is None else generator_from_state(saved)
    run.design = np.asarray(state["design"], np.float64)
    run.env.set_design(run.design)
    run.env.np_random.bit_generator.state = state["env_rng"]
    n = len(next(iter(state["current"].values())))
    run.C.load(state["current"], n % run.C.capacity, n, np.arange(n))
    run.p_rows = int(state["p_rows"])
    cap = run.P.capacity
    kept = len(next(iter(p_rows.values()))) if p_rows else 0
    idx = np.arange(run.p_rows - kept, run.p_rows) % cap
    run.P.load(p_rows, run.p_rows % cap, min(run.p_rows, cap), idx)
    run.start_obs[: len(state["start_obs"])] = state["start_obs"]
    if not bootstrap:
        if state["demos"] is not None:
            run.D = Demonstrations(state["demos"]["episodes"], state["demos"]["returns"])
        run.expert = state["expert"]
        run.demo_replacements = int(state["demo_replacements"])
        run.design_diagnostics = dict(state.get("design_diagnostics", {}))
    run.recent.clear()
    run.recent.extend((f, r) for f, r in state["recent"])
    run.progress = Progress(**state["progress"])
    # A bootstrap run ended there, and an extended run has more designs: go on to them.
    run.progress.done = run.progress.design_id >= run.total_designs
    run.designs = [DesignRecord(**d) for d in state["designs"]]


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
    return jax.tree_util.tree_unflatten(treedef, device_copies(list(leaves)))
