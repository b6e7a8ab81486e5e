"""PNG plots (matplotlib, Agg backend): the outcome curves of metrics.csv (the paper's Figs. 4-7) and a
tournament's cross table."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from piste.training.metrics import OUTCOMES, read_rows

_LABELS = {"win": "win", "lose": "lose", "draw": "draw", "foul_by_learner": "foul by learner",
           "foul_by_opponent": "foul by opponent", "foul_by_both": "foul by both", "timeout": "timeout"}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_metrics(csv_path: str | os.PathLike[str], png_path: str | os.PathLike[str], title: str = "") -> Path | None:
    """Outcome probabilities over the rolling window against training steps, stage starts marked."""
    if not Path(csv_path).exists():
        return None
    rows = read_rows(csv_path)
    if not rows:
        return None
    plt = _pyplot()
    steps = [int(r["step"]) for r in rows]
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=100)
    for k in OUTCOMES:
        ax.plot(steps, [float(r[k]) for r in rows], label=_LABELS[k], linewidth=1.4)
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


def plot_cross_table(names: list[str], scores: list[list[float | None]], ratings: list[float], png_path: str | os.PathLike[str]) -> Path:
    """A heat map of row-against-column scores beside a bar chart of ratings."""
    import numpy as np

    plt = _pyplot()
    n = len(names)
    m = np.array([[np.nan if v is None else v for v in row] for row in scores], dtype=float)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(6 + 0.6 * n, 1.5 + 0.5 * n), dpi=100,
                                 gridspec_kw={"width_ratios": [max(n, 2), 2]})
    im = ax.imshow(m, vmin=0, vmax=1, cmap="RdYlGn")
    short = [Path(x).stem if len(x) > 18 else x for x in names]
    ax.set_xticks(range(n), short, rotation=45, ha="right", fontsize=7)
    ax.set_yticks(range(n), short, fontsize=7)
    for i in range(n):
        for j in range(n):
            if not np.isnan(m[i, j]):
                ax.text(j, i, f"{m[i, j]:.2f}", ha="center", va="center", fontsize=7)
    ax.set_title("score of row against column", fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.046)
    order = np.argsort(ratings)
    bx.barh([short[i] for i in order], [ratings[i] for i in order], color="steelblue")
    bx.set_title("Elo", fontsize=9)
    bx.tick_params(labelsize=7)
    fig.tight_layout()
    out = Path(png_path)
    fig.savefig(out)
    plt.close(fig)
    return out
