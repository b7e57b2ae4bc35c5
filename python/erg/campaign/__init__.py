"""Randomized validation campaigns: many episodes, each an ordinary scenario.

``erg campaign [SPEC.toml] --episodes N`` draws N episodes from a spec (:mod:`.spec`; the
built-in ``default.toml`` when none is given) — scenes, targets, people and plant
mismatch — from one seed (:mod:`.sampling`), simulates each one exactly as ``erg simulate``
would (:mod:`.episode`), on this process, a local process pool or a Ray cluster
(:mod:`.executors`), journals one row per episode and summarizes them (:mod:`.results`,
:mod:`.plots`); :func:`run_campaign` does it all (:mod:`.run`).

An episode depends on (spec, seed, index) alone, so a campaign gives the same rows
(wall-clock times aside) on any number of workers, and each episode written back as a
scenario file replays bit for bit.
"""

from .episode import episode_scenario, episode_text, run_episode
from .run import run_campaign
from .sampling import sample_episode
from .spec import default_spec, load_spec, parse_spec

__all__ = ["default_spec", "episode_scenario", "episode_text", "load_spec", "parse_spec", "run_campaign",
           "run_episode", "sample_episode"]
