"""The report's across-seed statistics figures: IQM with 95% CIs (in the style of rliable's
interval plots), the design-change drop, and the learner's diagnostics.

Each ``plot_*`` function writes ``out_path`` (PNG) and the same figure as SVG beside it, and
returns the data it drew (JSON-able), as :mod:`~cosil.analysis.plots` does.
"""

from __future__ import annotations

import io
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from cosil.analysis import diagnostics, surrogate_rank
from cosil.analysis.results import RunData
from cosil.analysis.style import legend_below, mark_colour, method_color, method_label
from cosil.runs.atomic import atomic_write

__all__ = [
    "plot_design_drop",
    "plot_diagnostics",
    "plot_paired",
    "plot_score_intervals",
    "plot_surrogate_rank",
]

_DPI = 110
_ALPHA = 0.75  #: an interval bar's opacity
_PAIRED_ALPHA = 0.3  #: a paired interval bar's (its dots are drawn over it)
_X_MARGIN = 0.05  #: of the x range, each side: no mark sits on the axes' edge


def _save(fig: Figure, path: Path) -> None:
    """``path`` as PNG and ``path.with_suffix('.svg')`` as SVG, each written atomically; the
    SVG without a date and with fixed ids, so the same data gives the same file."""
    engine = fig.get_layout_engine()
    if isinstance(engine, ConstrainedLayoutEngine):  # inches: a label flush with the edge
        engine.set(w_pad=0.1)  # loses a pixel at another resolution
    for target, fmt in ((path, "png"), (path.with_suffix(".svg"), "svg")):
        buf = io.BytesIO()
        with matplotlib.rc_context({"svg.hashsalt": "cosil"}):
            fig.savefig(buf, format=fmt, dpi=_DPI, metadata={"Date": None})
        atomic_write(target, lambda f, b=buf: f.write(b.getvalue()))
        fig.set_layout_engine("none")  # laid out once: the SVG keeps the PNG's positions


#: characters per line of a method's label left of a row: a variant's long name wraps
_WRAP = 30


def _row_label(text: str) -> str:
    return textwrap.fill(text, _WRAP, break_on_hyphens=False, break_long_words=False)


def _size(labels: Sequence[str], panels: int, panel_width: float) -> tuple[float, float]:
    """A figure size that fits ``labels`` (wrapped, left of the first panel) beside ``panels``
    panels: about 0.08 in a character of the default font, 0.6 in a row."""
    longest = max((len(line) for t in labels for line in t.splitlines()), default=0)
    lines = sum(max(1, len(t.splitlines())) for t in labels)
    return 0.6 + 0.08 * longest + panel_width * panels, 0.35 * lines + 0.3 * len(labels) + 1.9


def _hide_row_labels(ax: Any) -> None:
    """The methods are named once, left of the first panel."""
    ax.tick_params(axis="y", labelleft=False, length=0)


def _pad_x(ax: Any) -> None:
    """A margin each side of the x range: a bar's end (sticky in matplotlib) or a dot at the
    extreme would otherwise sit on the axes' edge and look cut."""
    ax.use_sticky_edges = False
    ax.margins(x=_X_MARGIN)


def _interval_rows(
    ax: Any, rows: Sequence[tuple[str, dict[str, Any] | None]], xlabel: str, title: str
) -> None:
    """One horizontal row per (method, estimate): a bar over the CI, a tick at the point.
    Methods without an interval (one seed) get the tick only and "n/a" beside it; a row
    without an estimate stays empty. The caller names the rows (left of its first panel)."""
    for y, (method, est) in enumerate(rows):
        colour = method_color(method)
        if est is None or est["value"] is None:
            continue
        mark = "#000000"  # on the white axes
        if est["low"] is not None:
            ax.barh(
                y, est["high"] - est["low"], left=est["low"], height=0.6, color=colour, alpha=_ALPHA
            )
            mark = mark_colour(colour, _ALPHA)
        else:
            ax.annotate(
                "n/a (1 seed)",
                (est["value"], y),
                xytext=(6, 0),
                fontsize="small",
                textcoords="offset points",
                va="center",
            )
        ax.vlines(est["value"], y - 0.3, y + 0.3, color=mark, linewidth=2)
    ax.set_yticks(range(len(rows)))
    ax.set_ylim(len(rows) - 0.5, -0.5)  # first row on top
    _pad_x(ax)
    ax.set_xlabel(xlabel)
    ax.set_title(title)
    ax.grid(True, axis="x", alpha=0.3)
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)


def plot_score_intervals(task: str, data: Mapping[str, Any], out_path: Path) -> dict[str, Any]:
    """IQM of the best, the mean (over the optimised designs) and the final design score per
    run, 95% CIs, and P(X > baseline) of the best."""
    methods = data["methods"]
    improvement = data["improvement"]
    kinds = (("best", "best design"), ("mean", "mean over\noptimised designs"),
             ("final", "final design"))  # fmt: skip
    panels = len(kinds) + bool(improvement)
    labels = [_row_label(f"{method_label(m)} (n={e['best_iqm']['n']})") for m, e in methods.items()]
    fig = Figure(figsize=_size(labels, panels, 2.6), layout="constrained")
    axes = fig.subplots(1, panels, squeeze=False)[0]
    for i, (ax, (kind, title)) in enumerate(zip(axes, kinds, strict=False)):
        rows = [(m, e[f"{kind}_iqm"]) for m, e in methods.items()]
        _interval_rows(ax, rows, f"IQM of the\n{kind} design score", title)
        if i:
            _hide_row_labels(ax)
        else:
            ax.set_yticklabels(labels)
    if improvement:
        # The methods' rows, the baseline's left empty: one set of labels serves every panel.
        rows = [(m, improvement[m]["best"] if m in improvement else None) for m in methods]
        base = method_label(data["baseline"])
        title = "\n".join(["improvement over", *textwrap.wrap(base, 30)])
        _interval_rows(axes[-1], rows, "P(method > baseline),\nbest design score", title)
        _hide_row_labels(axes[-1])
        axes[-1].axvline(0.5, color="grey", linestyle="--", linewidth=1)
        axes[-1].set_xlim(-_X_MARGIN, 1 + _X_MARGIN)
    fig.suptitle(
        f"{task}: interquartile mean across seeds, {data['confidence']:.0%} "
        f"stratified-bootstrap CIs ({data['reps']} resamples)"
    )
    _save(fig, out_path)
    return dict(data)


def _paired_rows(
    ax: Any, rows: Sequence[tuple[str, Sequence[float], Any, str]], xlabel: str
) -> None:
    """Per (method, differences, mean estimate, note): each difference as a dot, the mean's CI
    as a bar, the mean as a tick, the note above the row; "n < 2" where there is no interval
    and nothing where there are no differences."""
    for y, (method, values, est, note) in enumerate(rows):
        if not len(values):
            continue
        colour = method_color(method)
        offsets = np.linspace(-0.2, 0.2, len(values)) if len(values) > 1 else [0.0]
        ax.scatter(values, y + np.asarray(offsets), s=14, color=colour, zorder=3)
        if est is not None and est["low"] is not None:
            ax.barh(y, est["high"] - est["low"], left=est["low"], height=0.6, color=colour,
                    alpha=_PAIRED_ALPHA)  # fmt: skip
            ax.vlines(est["value"], y - 0.3, y + 0.3, color=mark_colour(colour, _PAIRED_ALPHA),
                      linewidth=2)  # fmt: skip
        else:
            note = "; ".join(filter(None, [note, "n < 2: no interval"]))
        if note:
            ax.annotate(note, (0.01, y - 0.32), xycoords=("axes fraction", "data"),
                        fontsize="x-small", va="bottom")  # fmt: skip
    ax.set_yticks(range(len(rows)))
    ax.set_ylim(len(rows) - 0.5, -0.6)  # first row on top, room for its note
    _pad_x(ax)
    ax.axvline(0.0, color="grey", linestyle="--", linewidth=1)
    ax.set_xlabel(xlabel)
    ax.grid(True, axis="x", alpha=0.3)


def plot_paired(task: str, data: Mapping[str, Any], out_path: Path) -> dict[str, Any]:
    """Paired differences (method - reference) of the best, the mean (over the optimised
    designs) and the final design score per seed, with the mean's 95% CI; a fourth panel per
    design where runs replayed the same designs. One row per method in every panel, named
    once on the left."""
    comps = {m: e for m, e in data["comparisons"].items() if e["n"]}
    if not comps:
        raise ValueError("no method has a run paired with the reference")
    replayed = {m: e["per_design"] for m, e in comps.items() if e["per_design"]["n"]}
    panels = [("best", "best"), ("mean", "mean over\noptimised designs"), ("final", "final")]
    panels += [("design", "per design")] * bool(replayed)
    labels = [_row_label(f"{method_label(m)} (n={e['n']} pairs)") for m, e in comps.items()]
    fig = Figure(figsize=_size(labels, len(panels), 3.0), layout="constrained")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    ref = method_label(data["reference"])
    for i, (ax, (kind, title)) in enumerate(zip(axes, panels, strict=True)):
        if kind == "design":
            rows = [
                (m, [v for s in pd["per_seed"] for v in s["difference"]], pd["mean"],
                 f"{pd['n']} seeds, {pd['mean']['n']} designs")
                if (pd := replayed.get(m)) else (m, [], None, "")
                for m in comps
            ]  # fmt: skip
        else:
            rows = [
                (m, [d for p in e["pairs"] if (d := p[f"{kind}_difference"]) is not None],
                 e[kind] and e[kind]["mean_difference"], "")
                for m, e in comps.items()
            ]  # fmt: skip
        _paired_rows(ax, rows, "score difference\n(method - reference)")
        ax.set_title(title + ("\n(CI: seeds resampled)" if kind == "design" else ""))
        if i:
            _hide_row_labels(ax)
        else:
            ax.set_yticklabels(labels)
    fig.suptitle(
        f"{task}: paired by seed, method - {ref}\n{data['confidence']:.0%} CIs of the mean, "
        f"{data['method']} ({data['reps']} resamples)",
        fontsize="medium",
    )
    _save(fig, out_path)
    return dict(data)


def plot_design_drop(task: str, data: Mapping[str, Any], out_path: Path) -> dict[str, Any]:
    """Mean return change at a design change (first k on the new design vs last k on the old),
    as a difference and as a ratio, per method with 95% bootstrap CIs."""
    labels = [_row_label(f"{method_label(m)} (n={e['difference']['n']})")
              for m, e in data["methods"].items()]  # fmt: skip
    fig = Figure(figsize=_size(labels, 2, 3.4), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, key, xlabel in (
        (axes[0], "difference", "return change (new - old)"),
        (axes[1], "ratio", "return ratio (new / old)"),
    ):
        rows = [(m, e[key]) for m, e in data["methods"].items()]
        _interval_rows(ax, rows, xlabel, key)
        if ax is axes[1]:
            _hide_row_labels(ax)
        else:
            ax.set_yticklabels(labels)
        ax.axvline(1.0 if key == "ratio" else 0.0, color="grey", linestyle="--", linewidth=1)
    ks = sorted({p["k"] for e in data["methods"].values() for p in e["per_run"]})
    fig.suptitle(
        f"{task}: return at a design change (k = {'/'.join(map(str, ks))} episodes each side), "
        f"mean over seeds, {data['confidence']:.0%} CIs"
    )
    _save(fig, out_path)
    return dict(data)


def plot_diagnostics(
    task: str, runs_by_method: Mapping[str, Sequence[RunData]], out_path: Path
) -> dict[str, Any]:
    """One panel per :data:`~cosil.analysis.diagnostics.PANELS` entry with data: mean across
    seeds against episodes, a std band across seeds for each panel's first column. A panel of
    one constant value across the runs (alpha with ``auto_entropy`` off) is not drawn: the title
    says "alpha fixed at 0.2" (``data["fixed"]``). The methods and the line styles are named
    once, off the curves."""
    data = diagnostics.diagnostic_series(task, runs_by_method)
    if not data["methods"]:
        raise ValueError("no diagnostics.csv column has a value")
    present = [
        p
        for p in diagnostics.PANELS
        if any(c in e["columns"] for e in data["methods"].values() for c, _ in p.columns)
    ]
    fixed = {p.ylabel: v for p in present
             if (v := diagnostics.fixed_value(p, data["methods"])) is not None}  # fmt: skip
    shown, flat = [p for p in present if p.ylabel not in fixed], {}
    if not shown:  # nothing but constants: draw them, each around its value, no float noise
        shown, fixed, flat = present, {}, fixed
    data["fixed"] = fixed
    cols = min(3, len(shown))
    rows_n = -(-len(shown) // cols)
    fig = Figure(figsize=(4.4 * cols, 3.0 * rows_n + 0.5), layout="constrained")
    axes = fig.subplots(rows_n, cols, squeeze=False).ravel()
    seeds: dict[str, int] = {}
    styles: dict[str, str] = {}
    for ax, panel in zip(axes, shown, strict=False):
        drawn, panel_styles = _diagnostic_panel(ax, panel, data["methods"])
        if panel.ylabel in flat:
            value = flat[panel.ylabel]
            span = max(abs(value) * 0.1, 1e-6)
            ax.set_ylim(value - span, value + span)
            ax.ticklabel_format(axis="y", useOffset=False)
        for method, n in drawn.items():
            seeds[method] = max(n, seeds.get(method, 0))
        styles |= panel_styles
    for ax in axes[len(shown) :]:
        ax.set_visible(False)
    _diagnostic_legend(fig, axes[len(shown) :], seeds, styles)
    title = f"{task}: learner diagnostics, mean (band: +- std) across seeds"
    title += "".join(f"; {name} fixed at {v:g}" for name, v in fixed.items())
    fig.suptitle(title)
    _save(fig, out_path)
    return data


def _diagnostic_legend(
    fig: Figure, free: Sequence[Any], seeds: Mapping[str, int], styles: Mapping[str, str]
) -> None:
    """The methods' colours and the columns' line styles once for every panel: in a free
    panel's place, else below the panels; never over a curve."""
    handles = [Line2D([], [], color=method_color(m), linewidth=2) for m in seeds]
    handles += [Line2D([], [], color="grey", linestyle=st) for st in styles.values()]
    names = [_row_label(f"{method_label(m)} (n={n})") for m, n in seeds.items()] + list(styles)
    if len(free):
        free[0].set_visible(True)
        free[0].axis("off")
        free[0].legend(handles, names, loc="center", fontsize="small")
    else:
        legend_below(fig, handles, names)


def _diagnostic_panel(
    ax: Any, panel: diagnostics.Panel, methods: Mapping[str, Any]
) -> tuple[dict[str, int], dict[str, str]]:
    """Draw ``panel``; returns the seeds per method drawn and, where it draws more than one
    column, each column's line style (for the figure's legend)."""
    seeds: dict[str, int] = {}
    styles: dict[str, str] = {}
    for method, entry in methods.items():
        colour = method_color(method)
        for i, (column, style) in enumerate(panel.columns):
            series = entry["columns"].get(column)
            if series is None:
                continue
            x = np.array(series["episodes"])
            mean = _floats(series["mean"])
            # An episode without a value (no update ran in it) is skipped, not drawn as a gap.
            ok = np.isfinite(mean)
            ax.plot(x[ok], mean[ok], color=colour, linestyle=style, linewidth=1)
            seeds[method] = max(len(series["seeds"]), seeds.get(method, 0))
            styles[column] = style
            if i == 0 and len(series["seeds"]) > 1:
                std = _floats(series["std"])
                low, high = mean - std, mean + std
                ok &= np.isfinite(low) & np.isfinite(high)
                ax.fill_between(x[ok], low[ok], high[ok], color=colour, alpha=0.2, linewidth=0)
    ax.set_title(panel.title)
    ax.set_xlabel("episode")
    ax.set_ylabel(panel.ylabel)
    ax.grid(True, alpha=0.3)
    return seeds, styles if len(styles) > 1 else {}


def _floats(values: Sequence[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def plot_surrogate_rank(task: str, data: Mapping[str, Any], out_path: Path) -> dict[str, Any]:
    """``surrogate_rank_corr`` by optimised design: each seed thin, the mean over seeds bold
    (:func:`cosil.analysis.surrogate_rank.rank_correlation`)."""
    if not surrogate_rank.has_values(data):  # an axes with nothing on it says nothing
        raise ValueError("no design choice had 3 trained designs to rank yet")
    fig = Figure(figsize=(7.5, 4.4), layout="constrained")
    ax = fig.subplots()
    for method, e in data["methods"].items():
        colour = method_color(method)
        for values in e["per_seed"]:
            y = _floats(values)
            x = np.arange(1, len(y) + 1)
            ok = np.isfinite(y)
            ax.plot(x[ok], y[ok], color=colour, alpha=0.35, linewidth=0.8, marker=".")
        y = _floats(e["mean"])
        ok = np.isfinite(y)
        label = f"{method_label(method)}, mean over {len(e['seeds'])} seeds"
        ax.plot(np.array(e["design"])[ok], y[ok], color=colour, linewidth=2.2, marker="o",
                label=label)  # fmt: skip
    ax.axhline(0.0, color="grey", linestyle="--", linewidth=1, label="0: no better than chance")
    ax.set_ylim(-1.05, 1.05)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("optimised design: 1st, 2nd, ... after the bootstrap designs (its choice)")
    ax.set_ylabel("Spearman correlation,\nsurrogate value vs realised score")
    ax.set_title(f"{task}: does the surrogate rank the designs trained so far?")
    ax.grid(True, alpha=0.3)
    legend_below(fig, *ax.get_legend_handles_labels())
    _save(fig, out_path)
    return dict(data)
