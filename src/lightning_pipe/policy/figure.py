"""The paper's Fig. 5: ILC's light level over time against fixed baselines, with insets.

Traces are level-per-frame series (ILC solid blue, 0 % green dashed, 100 % red dashed as
in the paper); insets are frames the robot saw at chosen times, shown above the plot and
tied to it by lettered markers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lightning_pipe.atomic import atomic_path

STYLES = {
    "ilc": {"color": "tab:blue", "linestyle": "-", "linewidth": 2.0, "label": "ILC"},
    "fixed000": {"color": "tab:green", "linestyle": "--", "linewidth": 1.5, "label": "0 %"},
    "fixed100": {"color": "tab:red", "linestyle": "--", "linewidth": 1.5, "label": "100 %"},
    "oracle": {"color": "black", "linestyle": ":", "linewidth": 1.5, "label": "oracle"},
}


def pick_insets(levels: np.ndarray, count: int = 3) -> list[int]:
    """Positions worth showing: the brightest and darkest command and one in between.

    Returns up to ``count`` distinct positions in time order (fewer if the trace is short).
    """
    k = np.asarray(levels, dtype=np.float64)
    if len(k) == 0 or count < 1:
        return []
    chosen = [int(np.argmax(k)), int(np.argmin(k)),
              int(np.argmin(np.abs(k - 0.5 * (k.max() + k.min())) + 1e-9 * np.arange(len(k))))]
    # Pad with evenly spread positions when the candidates coincide (a flat trace).
    chosen += [int(p) for p in np.linspace(0, len(k) - 1, count).round()]
    chosen += list(range(len(k)))
    out: list[int] = []
    for p in chosen:
        if p not in out:
            out.append(p)
        if len(out) == count:
            break
    return sorted(out)


def plot_level_traces(output: str | Path, traces: Mapping[str, tuple[np.ndarray, np.ndarray]],
                      insets: Sequence[tuple[float, np.ndarray]] = (), title: str = "") -> Path:
    """Write the figure (PNG, matplotlib Agg) atomically.

    ``traces``: name -> (time in s, level in [0, 1]) per frame; ``insets``: (time in s,
    uint8 RGB image) pairs, lettered (a), (b), ... in the given order.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(insets)
    fig = plt.figure(figsize=(9.0, 4.8 if n else 3.2), dpi=120)
    grid = fig.add_gridspec(2 if n else 1, max(n, 1), height_ratios=[1.0, 1.3] if n else [1.0],
                            hspace=0.35, wspace=0.08)
    ax = fig.add_subplot(grid[-1, :])
    for name, (times, levels) in traces.items():
        style: dict[str, Any] = dict(STYLES.get(name, {"label": name}))
        ax.step(np.asarray(times), 100.0 * np.asarray(levels), where="post", **style)
    letters = "abcdefghijklmnopqrstuvwxyz"
    for i, (time_s, image) in enumerate(insets):
        inset = fig.add_subplot(grid[0, i])
        inset.imshow(np.asarray(image), interpolation="nearest")
        inset.set_title(f"({letters[i]}) t = {time_s:.1f} s", fontsize=9)
        inset.set_xticks([])
        inset.set_yticks([])
        ax.axvline(time_s, color="0.5", linewidth=0.8, linestyle=":")
        ax.annotate(f"({letters[i]})", (time_s, 104.0), ha="center", va="bottom", fontsize=9,
                    annotation_clip=False)
    ax.set_ylim(-5.0, 112.0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("light level (%)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center right", fontsize=8, framealpha=0.9)
    if title:
        fig.suptitle(title, fontsize=10)
    output = Path(output)
    with atomic_path(output) as tmp:
        fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)
    return output
