"""A whole campaign: episodes run, rows journaled, results written (:func:`run_campaign`)."""

from __future__ import annotations

import copy
import importlib.util
import json
import sys
from pathlib import Path
from typing import Any, Callable

from .episode import episode_name, episode_scenario, episode_text
from .executors import default_workers, run_local, run_ray
from .plots import save_histograms
from .results import Journal, summarize, worst, write_parquet

__all__ = ["available_engines", "run_campaign"]


def available_engines(spec: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """``spec`` without the engines that are not installed (MuJoCo is an extra), and
    their names.

    Raises:
        ValueError: none of the spec's engines is installed.
    """
    names = spec["plant"]["engine"]
    missing = [n for n in names if n == "mujoco" and importlib.util.find_spec("mujoco") is None]
    kept = [n for n in names if n not in missing]
    if not kept:
        raise ValueError(f"spec plant.engine {names}: not installed (pip install erg[mujoco])")
    out = copy.deepcopy(spec)
    out["plant"]["engine"] = kept
    return out, missing


def _check_resume(out: Path, spec: dict[str, Any], seed: int) -> None:
    """Record the campaign in ``out/campaign.json``, or check that the one there is this one."""
    path = out / "campaign.json"
    mine = {"seed": seed, "spec": spec}
    if path.exists():
        theirs = json.loads(path.read_text(encoding="utf-8"))
        if json.dumps(theirs, sort_keys=True) != json.dumps(json.loads(json.dumps(mine)), sort_keys=True):
            raise ValueError(f"{out} holds a campaign of another spec or seed ({path}); "
                             "use another --out, or the same spec and seed to continue it")
    else:
        path.write_text(json.dumps(mine, indent=2) + "\n", encoding="utf-8")


def run_campaign(spec: dict[str, Any], episodes: int, out: str | Path, *, seed: int = 0,
                 workers: int | None = None, ray: str | None = None, worst_count: int = 10,
                 progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Run (or continue) a campaign of ``episodes`` episodes and write its results to ``out``.

    Episodes already in ``out/rows.jsonl`` (an interrupted run of the same spec and seed)
    are not run again. Writes ``campaign.json`` (seed and spec), ``rows.jsonl`` (one row
    per episode, ``erg.campaign.episode.run_episode``), ``rows.parquet`` (with pyarrow),
    ``summary.json`` (``erg.campaign.results.summarize``), the histograms
    (``erg.campaign.plots``) and ``worst/episode-NNNNNN.toml``: the worst episodes
    (``erg.campaign.results.worst``) as scenario files ``erg simulate`` replays.

    Args:
        spec: a parsed spec (``erg.campaign.spec.load_spec``).
        episodes: how many (>= 1): episodes 0 .. episodes-1.
        out: the campaign's folder (created).
        seed: the campaign's seed (>= 0).
        workers: local processes (default: every core this process may use).
        ray: run on Ray instead: a cluster address, or "local" (``executors.run_ray``).
        worst_count: how many worst episodes to write as scenario files (besides every
            violating one).
        progress: called as ``progress(done, episodes)`` after each episode.

    Returns:
        The summary (also ``summary.json``), with ``engines_missing``: the spec's engines
        left out because they are not installed.

    Raises:
        ValueError: bad arguments, a spec whose episodes do not parse, or ``out`` holding
            another campaign.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    spec, missing = available_engines(spec)
    if missing:
        print(f"erg campaign: engine {', '.join(missing)} not installed; episodes use "
              f"{', '.join(spec['plant']['engine'])}", file=sys.stderr)
    # A spec whose episodes the scenario parser refuses fails here, not in every worker.
    # Every episode has the spec's [config], so the first one's horizon is theirs.
    horizon = episode_scenario(episode_text(spec, seed, 0)[0], 0).config.prediction.horizon
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _check_resume(out, spec, seed)

    journal = Journal(out / "rows.jsonl")
    try:
        todo = [i for i in range(episodes) if i not in journal.rows]
        done = episodes - len(todo)
        if progress is not None:
            progress(done, episodes)
        rows = (run_ray(spec, seed, todo, ray) if ray is not None
                else run_local(spec, seed, todo, workers or default_workers()))
        for row in rows:
            journal.append(row)
            done += 1
            if progress is not None:
                progress(done, episodes)
    finally:
        journal.close()

    rows = [r for r in journal.sorted_rows() if r["index"] < episodes]
    write_parquet(rows, out / "rows.parquet")
    summary = {"seed": seed, **summarize(rows, horizon), "engines_missing": missing}
    save_histograms(rows, out)
    folder = out / "worst"
    folder.mkdir(exist_ok=True)
    for stale in folder.glob("episode-*.toml"):
        stale.unlink()
    summary["worst"] = worst(rows, worst_count)
    for index in summary["worst"]:
        (folder / f"{episode_name(index)}.toml").write_text(episode_text(spec, seed, index)[0], encoding="utf-8")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return summary
