"""The built-in scenarios run to their full duration, once per test session, and their
independent safety report (``safety_monitor``): shared by ``test_sim.py`` and
``test_human.py`` so that no scenario is simulated twice."""

from __future__ import annotations

import dataclasses
import functools

from erg import scenarios
from erg.sim import simulate
from safety_monitor import Report, SafetyMonitor, scenario_obstacles


def scenario(name: str, approach_speed: float | None = None):
    sc = scenarios.load(name)
    if approach_speed is not None:
        sc = dataclasses.replace(sc, config=sc.config.updated({"humans": {"approach_speed": approach_speed}}))
    return sc


@functools.lru_cache(maxsize=None)
def run(name: str, approach_speed: float | None = None):
    """``erg.sim.simulate`` of the built-in ``name``, full duration."""
    return simulate(scenario(name, approach_speed))


@functools.lru_cache(maxsize=None)
def report(name: str, approach_speed: float | None = None) -> Report:
    """The monitor's verdict on that run's true state, every tick."""
    result = run(name, approach_speed)
    sc, log = result.scenario, result.log
    monitor = SafetyMonitor(sc.config.ee_speed.v_max, sc.config.ee_speed.omega_max)
    return monitor.check(log["q"], log["dq"], log["tau"], scenario_obstacles(sc, len(log["t"])))
