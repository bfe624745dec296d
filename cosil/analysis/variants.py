"""Variants of a method: runs of one method whose settings differ (an ablation such as
``--optimiser random`` or ``--omega-opt 0``, or an older cosil's rule) are reported side by
side, never pooled.

Within one task (robot and schedule) the runs of a method are split by their settings: every
``config.json`` field, completed as the run ran (``CoDesignConfig.as_ran``), except those that
say where or how it ran rather than what it computes (:data:`NOT_SETTINGS`). Where a method's
runs hold more than one set of settings, each set is a variant named by the fields on which it
departs from the method's presets (the robot, method, size preset and reward scale it names):
``coadapt[optimiser=random,random_samples=1]``. A set at its presets keeps the plain name, so
``--paired-reference coadapt`` still means Co-Adaptation as the paper runs it. Runs whose
settings all agree are never renamed.
"""

from __future__ import annotations

import dataclasses
import json
import re
import zlib
from collections.abc import Mapping, Sequence
from typing import Any

from cosil.coadapt.config import CoDesignConfig
from cosil.coadapt.presets import preset_values

__all__ = [
    "NOT_SETTINGS",
    "base_method",
    "by_variant",
    "method_slug",
    "variant_names",
    "variant_text",
]

#: Config fields that say where, how or how long a run ran (its seed, files, checkpoints,
#: bookkeeping, the number of designs it went to: a shorter run is an unfinished one), not
#: what it computes.
NOT_SETTINGS = frozenset(
    {"robot", "method", "seed", "designs", "cache_dir", "checkpoint_minutes", "share_bootstrap",
     "pso_record_positions"}
)  # fmt: skip
#: the layers a variant's departures are measured from, and their values in the paper
_LAYERS = {"preset": "paper", "reward_scale": "paper"}


def _settings(config: Mapping[str, Any]) -> dict[str, str]:
    """``config``'s settings as canonical JSON text; a design sequence counts as given or not
    (each seed's replayed sequence differs: the variant is replaying one)."""
    full = CoDesignConfig.as_ran(dict(config))
    full = {k: _as_default_type(k, v) for k, v in full.items()}
    out = {k: json.dumps(v, sort_keys=True) for k, v in full.items() if k not in NOT_SETTINGS}
    if "design_sequence" in out:
        out["design_sequence"] = '"given"' if full["design_sequence"] else '"none"'
    return out


_DEFAULTS = CoDesignConfig.defaults()


def _as_default_type(name: str, value: Any) -> Any:
    """``0`` as ``0.0`` where the field is a float (a TOML file writes ``omega_opt = 0``, the
    flag ``--omega-opt 0`` gives 0.0): the same setting is one variant."""
    is_int = isinstance(value, int) and not isinstance(value, bool)
    return float(value) if is_int and isinstance(_DEFAULTS.get(name), float) else value


def _preset_text(config: Mapping[str, Any]) -> dict[str, str] | None:
    """The settings the run's presets alone give (canonical JSON), or None where they cannot
    be built (a robot not registered in this process, a preset name cosil lacks)."""
    try:
        values = preset_values(
            str(config["robot"]), str(config["method"]),
            str(config.get("preset", "paper")), str(config.get("reward_scale", "paper")),
        )  # fmt: skip
    except (KeyError, ValueError, TypeError):
        return None
    return _settings(values | {k: config[k] for k in _LAYERS if k in config})


def variant_names(method: str, configs: Sequence[Mapping[str, Any]]) -> list[str]:
    """The report name of each run of ``method`` (``configs``: one task's runs of it): the
    method itself where the runs share their settings, else ``method[field=value,...]``."""
    settings = [_settings(c) for c in configs]
    texts = [json.dumps(s, sort_keys=True) for s in settings]
    first: dict[str, Mapping[str, Any]] = {}  # each set of settings, with its first run
    for text, config in zip(texts, configs, strict=True):
        first.setdefault(text, config)
    if len(first) <= 1:
        return [method] * len(configs)
    keys = sorted({k for s in settings for k in s}, key=lambda k: (k not in _LAYERS, k))
    differ = [k for k in keys if len({s.get(k) for s in settings}) > 1]
    layers = {k: json.dumps(v) for k, v in _LAYERS.items()}
    names: dict[str, str] = {}
    for text, config in first.items():
        s, ref = json.loads(text), _preset_text(config)
        # No presets to compare with (a robot not registered here): no set is taken for the
        # method as the paper runs it; each is named by every differing field.
        gone = (
            differ if ref is None else [k for k in differ if s.get(k) != layers.get(k, ref.get(k))]
        )
        names[text] = _name(method, s, gone)
    # A safety net: sets must never share a name (they would be pooled); name every field.
    if len(set(names.values())) < len(names):
        names = {t: _name(method, json.loads(t), differ) for t in first}
    return [names[t] for t in texts]


def by_variant(members: Sequence[Any]) -> dict[str, list[Any]]:
    """``{method or variant: its runs, by seed}`` of one task's runs, each run's ``variant``
    set (``RunData``, not imported here: results imports this module)."""
    methods: dict[str, list[Any]] = {}
    for r in members:
        methods.setdefault(r.method, []).append(r)
    named: list[Any] = []
    for method, rs in methods.items():
        names = variant_names(method, [r.config for r in rs])
        named += [
            dataclasses.replace(r, variant=None if n == method else n)
            for r, n in zip(rs, names, strict=True)
        ]
    by_method: dict[str, list[Any]] = {}
    for r in sorted(named, key=lambda r: (str(r.seed), str(r.path))):
        by_method.setdefault(r.reported_method, []).append(r)
    return by_method


def _name(method: str, settings: Mapping[str, str], keys: Sequence[str]) -> str:
    if not keys:
        return method
    parts = [f"{k}={_short(json.loads(settings[k]) if k in settings else None)}" for k in keys]
    return f"{method}[{','.join(parts)}]"


def _short(value: Any) -> str:
    if isinstance(value, str):
        return value
    return json.dumps(value, separators=(",", ":"))


def base_method(name: str) -> str:
    """``coadapt`` of ``coadapt[optimiser=random]``."""
    return name.split("[", 1)[0]


def variant_text(name: str) -> str:
    """``optimiser=random, random_samples=1`` of ``coadapt[optimiser=random,random_samples=1]``;
    empty for a plain method."""
    inside = name[len(base_method(name)) :]
    return inside[1:-1].replace(",", ", ") if inside.startswith("[") else ""


def method_slug(name: str) -> str:
    """``name`` fit for a file name; a variant's ends in a hash of its whole name, so that two
    names that read alike stay apart and a long one can be cut."""
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-") or "method"
    if name == base_method(name):
        return slug
    return f"{slug[:80]}-{zlib.crc32(name.encode()):08x}"
