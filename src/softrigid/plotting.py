"""Figures of fingers and closing motions (matplotlib, no screen needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from .gripper import ClosingSweep
from .kinematics import forward


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_closing(ax, sweeps: Sequence[ClosingSweep], title: str, color: str, snapshots: int = 5,
                 plane: tuple[int, int] = (0, 1)) -> None:
    """Finger shapes at a few tensions and the fingertip trajectories, on one axes (mm)."""
    i, j = plane
    for sweep in sweeps:
        steps = np.unique(np.linspace(0, len(sweep.tensions) - 1, snapshots).round().astype(int))
        for k, s in enumerate(steps):
            line = forward(sweep.chain, sweep.q[s]).centerline() * 1e3
            alpha = 0.25 + 0.75 * k / max(len(steps) - 1, 1)
            label = f"shape at {sweep.tensions[s]:.2g} N" if sweep is sweeps[0] else None
            ax.plot(line[:, i], line[:, j], "-", color=color, alpha=alpha, lw=2.5, solid_capstyle="round", label=label)
        tips = sweep.tip_positions * 1e3
        ax.plot(tips[:, i], tips[:, j], "--", color="k", lw=1.2,
                label="fingertip trajectory" if sweep is sweeps[0] else None)
        ax.plot(tips[-1, i], tips[-1, j], "o", color="k", ms=4)
    ax.axhline(0.0, color="0.4", lw=3, label="palm")
    ax.set_aspect("equal")
    ax.set_xlabel("palm x (mm)")
    ax.set_ylabel("palm y (mm)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower center")


def plot_closing_comparison(configurations: Sequence[tuple[str, Sequence[ClosingSweep]]], path: Path,
                            unobstructed: Optional[Sequence[ClosingSweep]] = None,
                            colors: Sequence[str] = ("tab:blue", "tab:red", "tab:green", "tab:purple")) -> list[Path]:
    """One panel per configuration, plus a panel comparing the fingertip paths.

    The last panel shows the first finger's fingertip height against its travel toward
    the palm centre: from ``unobstructed`` sweeps (one per configuration, the finger
    closing alone past the point where it would meet the other) when given, else from
    the configurations' own sweeps. Writes ``path`` (PNG) and an SVG beside it.
    """
    plt = _pyplot()
    n = len(configurations)
    fig, axes = plt.subplots(1, n + 1, figsize=(4.6 * (n + 1), 4.8), constrained_layout=True)
    for ax, (label, sweeps), color in zip(axes, configurations, colors):
        draw_closing(ax, sweeps, label, color)
    ax = axes[-1]
    paths = unobstructed if unobstructed is not None else [sweeps[0] for _, sweeps in configurations]
    for (label, sweeps), free, color in zip(configurations, paths, colors):
        base = free.chain.base[:3, 3]
        inward = free.chain.base[:3, 1]  # the finger's closing side, in the palm frame
        travel = (free.tip_positions - base) @ inward * 1e3
        ax.plot(travel, free.tip_positions[:, 1] * 1e3, "-", color=color, lw=2, label=label.split(":")[0])
        met = sweeps[0].tip_positions[-1]
        ax.plot((met - base) @ inward * 1e3, met[1] * 1e3, "o", color=color, ms=7,
                label=f"{label.split(':')[0]}: fingertips meet ({sweeps[0].tensions[-1]:.2g} N)")
    ax.axhline(0.0, color="0.4", lw=3)
    ax.set_xlabel("fingertip travel toward the palm centre (mm)")
    ax.set_ylabel("fingertip height above the palm (mm)")
    ax.set_title("fingertip paths (one finger closing alone)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    svg = path.with_suffix(".svg")
    fig.savefig(svg)
    plt.close(fig)
    return [path, svg]
