"""A campaign's rows on disk, and what is made of them.

``rows.jsonl`` is the journal: one JSON object per finished episode, appended and flushed
as each finishes, in the order they finish. It is what makes a campaign resumable: the
episodes it holds are not run again (a line cut short by an interruption is dropped).
When the campaign ends the rows, sorted by episode, are also written as ``rows.parquet``
if pyarrow is installed; :func:`summarize` makes ``summary.json``; :func:`worst` picks
the episodes written back as scenario files.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..metrics import CLASSES, REST_SPEED

__all__ = ["DISTANCE_CLASSES", "Journal", "summarize", "worst", "write_parquet"]

#: The classes whose worst margin is a distance (m).
DISTANCE_CLASSES = ("obstacles", "humans", "self_collision")


class Journal:
    """The rows of the campaign in ``path`` (``rows.jsonl``): those already there, and
    those appended.

    Args:
        path: the JSONL file (created if missing).
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.rows: dict[int, dict[str, Any]] = {}
        if self.path.exists():
            good = []
            for line in self.path.read_text(encoding="utf-8").splitlines():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:  # cut short by an interruption
                    continue
                self.rows[row["index"]] = row
                good.append(line)
            # Rewritten without a broken line, so that appends start on a fresh line.
            self.path.write_text("".join(f"{line}\n" for line in good), encoding="utf-8")
        self._file = self.path.open("a", encoding="utf-8")

    def append(self, row: dict[str, Any]) -> None:
        """Add a finished episode's row (written and flushed at once)."""
        self._file.write(json.dumps(row, default=_json_default) + "\n")
        self._file.flush()
        self.rows[row["index"]] = row

    def close(self) -> None:
        self._file.close()

    def sorted_rows(self) -> list[dict[str, Any]]:
        """Every row, by episode index."""
        return [self.rows[i] for i in sorted(self.rows)]


def _json_default(x):
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    raise TypeError(f"not JSON-serializable: {x!r}")


def write_parquet(rows: list[dict[str, Any]], path: str | Path) -> Path | None:
    """The rows as a Parquet file, or None (nothing written) without pyarrow."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    columns = list(dict.fromkeys(k for row in rows for k in row))
    table = pa.Table.from_pylist([{k: row.get(k) for k in columns} for row in rows])
    pq.write_table(table, path)
    return Path(path)


def _margin(row: dict[str, Any], name: str) -> float:
    """The worst margin of class ``name`` in ``row`` (inf where the class had none)."""
    value = row.get(f"classes.{name}.worst_margin")
    return math.inf if value is None else value


def _percentiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"count": 0, "p50": None, "p90": None, "p99": None, "max": None}
    a = np.array(values, dtype=float)
    return {"count": int(a.size), "p50": float(np.percentile(a, 50)), "p90": float(np.percentile(a, 90)),
            "p99": float(np.percentile(a, 99)), "max": float(a.max())}


def _violations(rows: list[dict[str, Any]], horizon: float) -> dict[str, Any]:
    by_class = {}
    for name in CLASSES:
        hit = [r["index"] for r in rows if r[f"classes.{name}.violations"] > 0]
        by_class[name] = {"episodes": len(hit), "ticks": sum(r[f"classes.{name}.violations"] for r in rows),
                          "which": hit[:100]}
    touched = [r for r in rows if r["contact.time"] is not None]
    # The arm at rest after a halt: the obstacle or person came to it (README: "a person can
    # still walk into a stopped arm"); the others are the governor's to answer for.
    stopped = [r["index"] for r in touched if r["contact.halted_for"] > 0.0 and r["contact.arm_speed"] < REST_SPEED]
    # What the guarantee says of each contact: none if Δ was 0 from the first tick (the
    # episode began outside the safe set), none if Δ had been 0 for at least the prediction
    # horizon (the DSM covers the obstacles' and people's speed bounds over the horizon only;
    # beyond it the terminal set assumes they stand still, docs/method.md §10.3). Any other
    # contact is one the governor should have prevented.
    from_start = [r["index"] for r in touched if r["contact.halted_for"] > 0.0
                  and r["contact.halted_for"] >= r["contact.time"] - 1e-9]
    beyond = [r["index"] for r in touched if r["index"] not in from_start and r["contact.halted_for"] >= horizon]
    return {"episodes": sum(r["violations"] > 0 for r in rows), "by_class": by_class,
            "contacts": {"episodes": len(touched), "arm_at_rest_after_halt": len(stopped),
                         "arm_moving": [r["index"] for r in touched if r["index"] not in stopped][:100],
                         "horizon": horizon, "halted_from_start": len(from_start),
                         "halted_beyond_horizon": len(beyond),
                         "unexplained": [r["index"] for r in touched
                                         if r["index"] not in from_start and r["index"] not in beyond][:100]}}


def summarize(rows: list[dict[str, Any]], horizon: float) -> dict[str, Any]:
    """The campaign's summary (``summary.json``).

    Args:
        rows: the episodes' rows.
        horizon: the episodes' prediction horizon, s (``[prediction] horizon``).

    Returns:
        ``episodes``; ``engines`` (episodes per engine); ``violations`` (episodes with
        any; per class the episodes, the violating ticks and up to 100 episode indices;
        ``contacts``: the episodes in which the arm touched an obstacle or a person, how
        many with the arm at rest after a halt — the obstacle came to the stopped arm —
        and up to 100 of the others; how many with Δ = 0 from the first tick
        (``halted_from_start``: the episode began outside the safe set), how many after Δ
        had been 0 for at least ``horizon`` (``halted_beyond_horizon``: beyond what the
        prediction covers), and up to 100 of the rest, ``unexplained``: contacts the
        guarantee covers), and the same for the episodes ``within_bounds``; ``reach_rate`` (the
        fraction of episodes whose expectation was met: target reached, or for an
        inadmissible one, settled at an approximation) with its parts
        (``targets``); ``time_to_target`` (s from a reached target's setting to its
        reaching: percentiles); ``min_distance`` (per distance class: the smallest worst
        margin, m, its episode, and percentiles of the per-episode worst margins);
        ``step_time`` (s: the median of the episodes' medians, the largest p99 and max);
        ``wall_time_per_episode`` (s).
    """
    n = len(rows)
    inside = [r for r in rows if r["within_bounds"]]
    reach = [r for r in rows if r["target.outcome"] == "reach"]
    approx = [r for r in rows if r["target.outcome"] == "approximation"]
    distances = {}
    for name in DISTANCE_CLASSES:
        margins = [(_margin(r, name), r["index"]) for r in rows if math.isfinite(_margin(r, name))]
        if margins:
            values = np.array([m for m, _ in margins])
            m, i = min(margins)
            distances[name] = {"min": m, "episode": i, "episodes": len(margins),
                               "p1": float(np.percentile(values, 1)), "p10": float(np.percentile(values, 10)),
                               "p50": float(np.percentile(values, 50))}
        else:
            distances[name] = {"min": None, "episode": None, "episodes": 0}
    engines: dict[str, int] = {}
    for r in rows:
        engines[r["engine"]] = engines.get(r["engine"], 0) + 1
    return {
        "episodes": n,
        "engines": engines,
        "violations": _violations(rows, horizon),
        "within_bounds": {"episodes": len(inside), "violations": _violations(inside, horizon)},
        "reach_rate": sum(bool(r["target.met"]) for r in rows) / n if n else None,
        "targets": {
            "reach": {"episodes": len(reach), "reached": sum(bool(r["target.met"]) for r in reach)},
            "approximation": {"episodes": len(approx), "settled": sum(bool(r["target.met"]) for r in approx)},
        },
        "time_to_target": _percentiles([r["target.reached_time"] - r["target.time_set"] for r in reach
                                        if r["target.reached_time"] is not None]),
        "min_distance": distances,
        "step_time": {
            "median": float(np.median([r["step_time.median"] for r in rows])) if n else None,
            "p99_max": max((r["step_time.p99"] for r in rows), default=None),
            "max": max((r["step_time.max"] for r in rows), default=None),
        },
        "wall_time_per_episode": _percentiles([r["wall_time"] for r in rows]),
    }


def worst(rows: list[dict[str, Any]], count: int) -> list[int]:
    """The episodes to write back as scenario files: every one with a violation, and the
    ``count`` worst by (most violating ticks, expectation not met, least distance
    margin); by index."""
    def badness(r):
        return (-r["violations"], bool(r["target.met"]), min(_margin(r, c) for c in DISTANCE_CLASSES))

    ranked = sorted(rows, key=badness)
    chosen = {r["index"] for r in ranked[:count]} | {r["index"] for r in rows if r["violations"] > 0}
    return sorted(chosen)
