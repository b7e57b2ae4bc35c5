"""Histograms of a campaign's rows (PNG, matplotlib's Agg backend)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

__all__ = ["HISTOGRAMS", "save_histograms"]

#: File stem -> (title, x label, the value of a row, or None where it has none).
HISTOGRAMS = {
    "hist_obstacle_distance": ("worst obstacle distance per episode (people included)", "m",
                               lambda r: r["classes.obstacles.worst_margin"]),
    "hist_human_distance": ("worst robot–person distance per episode", "m",
                            lambda r: r["classes.humans.worst_margin"]),
    "hist_self_distance": ("worst self distance per episode", "m",
                           lambda r: r["classes.self_collision.worst_margin"]),
    "hist_torque_margin": ("worst torque margin per episode", "N·m",
                           lambda r: r["classes.torque.worst_margin"]),
    "hist_time_to_target": ("time from setting the judged target to reaching it", "s",
                            lambda r: None if r["target.reached_time"] is None
                            else r["target.reached_time"] - r["target.time_set"]),
    "hist_step_time": ("median gov.step + gov.torque time per episode", "µs",
                       lambda r: 1e6 * r["step_time.median"]),
}


def save_histograms(rows: list[dict[str, Any]], out_dir: str | Path) -> list[Path]:
    """One histogram per entry of :data:`HISTOGRAMS` that has values, in ``out_dir``.

    Returns:
        The files written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for stem, (title, unit, value) in HISTOGRAMS.items():
        values = [v for v in map(value, rows) if v is not None and math.isfinite(v)]
        if not values:
            continue
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.hist(values, bins=min(50, max(5, len(values) // 5)), color="tab:blue")
        ax.set_title(f"{title} ({len(values)} episodes)", fontsize=10)
        ax.set_xlabel(unit)
        ax.set_ylabel("episodes")
        if unit == "m":
            ax.axvline(0.0, color="tab:red", lw=1)
        fig.tight_layout()
        path = out / f"{stem}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    return written
