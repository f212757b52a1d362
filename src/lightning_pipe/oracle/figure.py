"""A schedule over time with representative frames as insets (the paper's Fig. 1(a)).

The level k_t is drawn against the frame index on the K discrete levels; a few frames,
spread over the sequence, are shown above it relit at the level the schedule chose,
each linked to its point on the curve by a red box and marker.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lightning_pipe.atomic import atomic_path
from lightning_pipe.imaging import linear_to_rgb8
from lightning_pipe.relight import DecompositionTable
from lightning_pipe.schedules import Schedule


def representative_rows(n_frames: int, count: int) -> np.ndarray:
    """``count`` rows at the centres of equal segments of the sequence."""
    count = max(1, min(count, n_frames))
    return np.unique(((np.arange(count) + 0.5) * n_frames / count).astype(int).clip(0, n_frames - 1))


def plot_schedule(path: str | Path, schedule: Schedule, table: DecompositionTable,
                  title: str = "", insets: int = 5, compare: Schedule | None = None) -> Path:
    """Write the figure as PNG atomically; ``compare`` adds a second trace (e.g. the policy)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import ConnectionPatch

    rows = representative_rows(len(schedule), insets)
    images = table.relit_at(rows.tolist(), schedule.level[rows].tolist())
    fig = plt.figure(figsize=(max(6.0, 1.9 * len(rows)), 4.6), dpi=120)
    grid = fig.add_gridspec(2, len(rows), height_ratios=[1.0, 1.5], hspace=0.35)
    curve = fig.add_subplot(grid[1, :])
    x = schedule.frame_index
    curve.step(x, 100 * schedule.level, where="post", color="tab:orange", lw=2,
               label=f"{schedule.name} $k_t$")
    if compare is not None:
        curve.step(compare.frame_index, 100 * compare.level, where="post", color="tab:blue",
                   lw=1.2, alpha=0.8, label=f"{compare.name} $k_t$")
    curve.set_yticks(100 * schedule.levels)
    curve.set_ylim(-5, 105)
    curve.set_xlim(x[0], x[-1] if len(x) > 1 else x[0] + 1)
    curve.set_xlabel("frame")
    curve.set_ylabel("light level (%)")
    curve.grid(alpha=0.3)
    curve.legend(loc="upper right", fontsize=8)
    for i, row in enumerate(rows):
        ax = fig.add_subplot(grid[0, i])
        ax.imshow(linear_to_rgb8(images[i]))
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_edgecolor("red")
            spine.set_linewidth(2)
        level = 100 * float(schedule.level[row])
        ax.set_title(f"t={int(x[row])}, {level:.0f}%", fontsize=8)
        curve.plot([x[row]], [level], "s", mfc="none", mec="red", ms=9, mew=2)
        fig.add_artist(ConnectionPatch(xyA=(0.5, 0.0), coordsA=ax.transAxes,
                                       xyB=(x[row], level), coordsB=curve.transData,
                                       color="red", lw=0.8, alpha=0.7))
    if title:
        fig.suptitle(title)
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fig.savefig(fh, format="png", bbox_inches="tight")
    plt.close(fig)
    return path
