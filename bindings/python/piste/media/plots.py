"""PNG plots (matplotlib, Agg backend): the outcome curves of metrics.csv (the paper's Figs. 4-7) and a
tournament's cross table."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from piste.files import read_rows
from piste.run_folder import LEARNER_OUTCOMES

_LABELS = {
    "win": "win",
    "lose": "lose",
    "draw": "draw",
    "foul_by_learner": "foul by learner",
    "foul_by_opponent": "foul by opponent",
    "foul_by_both": "foul by both",
    "timeout": "timeout",
}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_metrics(
    csv_path: str | os.PathLike[str],
    png_path: str | os.PathLike[str],
    title: str = "",
    shown: tuple[str, ...] = LEARNER_OUTCOMES,
) -> Path | None:
    """Outcome probabilities over the rolling window against training steps, stage starts marked: a
    line for each outcome in `shown` (the sport's, `metrics.sport_outcomes`) and any other that
    occurred."""
    if not Path(csv_path).exists():
        return None
    rows = read_rows(csv_path)
    if not rows:
        return None
    plt = _pyplot()
    steps = [int(r["step"]) for r in rows]
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=100)
    for k in LEARNER_OUTCOMES:
        values = [float(r[k]) for r in rows]
        if k in shown or any(values):
            ax.plot(steps, values, label=_LABELS[k], linewidth=1.4)
    prev = None
    for r in rows:
        if r["stage"] != prev:
            if prev is not None:
                ax.axvline(int(r["step"]), color="grey", linestyle=":", linewidth=1)
            ax.text(int(r["step"]), 1.02, r["stage"], fontsize=7, color="grey", transform=ax.get_xaxis_transform())
            prev = r["stage"]
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("training steps")
    ax.set_ylabel("probability (rolling window of episodes)")
    if title:
        ax.set_title(title, fontsize=10, pad=14)
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8)
    fig.tight_layout()
    out = Path(png_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, out)
    return out


def plot_cross_table(
    names: list[str],
    scores: list[list[float | None]],
    ratings: list[float],
    png_path: str | os.PathLike[str],
    full: list[str] | None = None,
) -> Path:
    """A heat map of row-against-column scores beside a bar chart of ratings. `names` label the players
    (unique: equal names would merge into one bar); `full`, their full names, are listed beneath
    wherever they differ from the label."""
    import numpy as np

    plt = _pyplot()
    n = len(names)
    legend = [f"{x} = {f}" for x, f in zip(names, full or names) if x != f]
    m = np.array([[np.nan if v is None else v for v in row] for row in scores], dtype=float)
    fig, (ax, bx) = plt.subplots(
        1,
        2,
        figsize=(6 + 0.6 * n, 1.5 + 0.5 * n + 0.16 * len(legend)),
        dpi=100,
        gridspec_kw={"width_ratios": [max(n, 2), 2]},
    )
    im = ax.imshow(m, vmin=0, vmax=1, cmap="RdYlGn")
    ax.set_xticks(range(n), names, rotation=45, ha="right", fontsize=7)
    ax.set_yticks(range(n), names, fontsize=7)
    for i in range(n):
        for j in range(n):
            if not np.isnan(m[i, j]):
                ax.text(j, i, f"{m[i, j]:.2f}", ha="center", va="center", fontsize=7)
    ax.set_title("score of row against column", fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.046)
    order = np.argsort(ratings)
    bx.barh([names[i] for i in order], [ratings[i] for i in order], color="steelblue")
    bx.set_title("Elo", fontsize=9)
    bx.tick_params(labelsize=7)
    # The legend (one line per player whose label is not its full name) in a band beneath the axes.
    band = (0.16 * len(legend) + 0.1) / fig.get_size_inches()[1] if legend else 0.0
    fig.tight_layout(rect=(0, band, 1, 1))
    if legend:
        fig.text(0.01, 0.02, "\n".join(legend), fontsize=6, family="monospace", va="bottom")
    out = Path(png_path)
    fig.savefig(out)
    plt.close(fig)
    return out


#: The paper's layout (Figs. 4-7): the five outcomes of the learner, the opponent's fouls thinner.
PAPER_LINES = (
    ("win", "win", "tab:green", 1.6),
    ("lose", "lose", "tab:red", 1.6),
    ("draw", "draw", "tab:blue", 1.6),
    ("foul_by_learner", "foul", "tab:orange", 1.6),
    ("timeout", "timeout", "tab:grey", 1.6),
    ("foul_by_opponent", "foul by opponent", "tab:purple", 0.8),
)


def plot_outcome_panels(
    panels: list[tuple[str, list[dict[str, str]]]], png_path: str | os.PathLike[str], title: str = ""
) -> Path:
    """The paper's figure layout: one panel per setting (its title, its metrics.csv rows), each with the
    win / lose / draw / foul / timeout probabilities against training steps. A panel without rows says
    so instead of a plot."""
    plt = _pyplot()
    n = max(1, len(panels))
    cols = min(n, 3)
    nrows = (n + cols - 1) // cols
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.2 * nrows + 0.6), dpi=100, squeeze=False)
    for k, ax in enumerate(axes.flat):
        if k >= len(panels):
            ax.axis("off")
            continue
        name, rows = panels[k]
        ax.set_title(name, fontsize=8)
        ax.set_ylim(-0.02, 1.02)
        ax.tick_params(labelsize=7)
        if not rows:
            ax.text(0.5, 0.5, "no curve (not run)", ha="center", va="center", fontsize=9, transform=ax.transAxes)
            continue
        steps = [int(r["step"]) for r in rows]
        for prev, r in zip(rows, rows[1:]):
            if r["stage"] != prev["stage"]:  # a stage starts: the opponent changes (self-play after 500k)
                ax.axvline(int(r["step"]), color="grey", linestyle=":", linewidth=0.8)
        for key, label, colour, width in PAPER_LINES:
            ax.plot(
                steps,
                [float(r[key]) for r in rows],
                label=label,
                color=colour,
                linewidth=width,
                linestyle="--" if width < 1 else "-",
            )
        ax.set_xlabel("training steps", fontsize=8)
        ax.set_ylabel("probability", fontsize=8)
    handles, labels = next(((a.get_legend_handles_labels()) for a in axes.flat if a.lines), ([], []))
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.95 if title else 1))
    out = Path(png_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp.png")
    fig.savefig(tmp, metadata={"Software": None})  # no version stamp: the same rows give the same bytes
    plt.close(fig)
    os.replace(tmp, out)
    return out
