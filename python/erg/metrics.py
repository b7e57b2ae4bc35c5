"""Run metrics: what a simulated (or real) run is judged by, from its per-tick log.

Per constraint class (:data:`CLASSES`) the margin to the hard limit (not to the governor's
δ margins) at every tick, its worst value and when, and the violating ticks (a violation
is a strict exceedance); whether the expected target was reached, or for an inadmissible
one whether the arm settled at an admissible approximation; the step times; how often each
class limited Δ; and the halts — the stretches of Δ = 0 and how long PD+g takes to bring
the arm to rest in each (:func:`halts`, :func:`halt_metrics`, with the controller model's
prediction :func:`stopping_time`). :func:`run_metrics` is the ``metrics.json`` of
``erg simulate`` and ``erg run``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .dsm import DynamicSafetyMargin
from .ik import rotation_vector

if TYPE_CHECKING:
    from .scenarios import Scenario

__all__ = ["CLASSES", "DT", "REST_SPEED", "SETTLE_HOLD", "Halt", "halt_metrics", "halts", "run_metrics", "stopping_time"]

#: Control period, s (1 kHz): of the simulation (``erg.sim`` uses it) and of the logs judged.
DT = 1e-3

#: The constraint classes the metrics judge, with the unit of their margin.
CLASSES = {
    "torque": "N·m",
    "joint_position": "rad",
    "joint_speed": "rad/s",
    "ee_linear_speed": "m/s",
    "ee_angular_speed": "rad/s",
    "obstacles": "m",
    "humans": "m",
    "self_collision": "m",
}

#: Final stretch over which an "approximation" must stay inside its tolerance band, s.
SETTLE_HOLD = 0.5

#: Joint speed (rad/s) below which, on every joint, the arm counts as at rest.
REST_SPEED = 0.01


# --------------------------------------------------------------------------
# Halting: Δ = 0 freezes q_v; PD+g brings the arm to rest
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Halt:
    """One stretch of Δ = 0 in a run.

    Attributes:
        start: when Δ reached 0, s.
        end: when Δ became > 0 again (None: it stayed 0 to the end), s.
        rest: when the arm came to rest (every joint slower than the rest speed, from
            then until ``end``), or None if it did not before ``end``, s.
        time_to_rest: ``rest − start`` (None if it did not come to rest), s.
        speed_at_start: the largest joint speed when Δ reached 0, rad/s.
    """

    start: float
    end: float | None
    rest: float | None
    time_to_rest: float | None
    speed_at_start: float


def halts(t: np.ndarray, dq: np.ndarray, delta: np.ndarray, rest_speed: float = REST_SPEED) -> list[Halt]:
    """The stretches of Δ = 0 in a run and how long the arm took to stop in each.

    Args:
        t: (N,) times, s.
        dq: (N, n) true joint speeds, rad/s.
        delta: (N,) Δ, rad/s (exactly 0 when halted: Δ = max(0, ...)).
        rest_speed: at rest when every |q̇_i| is below it, rad/s.

    Returns:
        The halts in time order.
    """
    halted = delta <= 0.0
    speed = np.abs(dq).max(axis=1)
    edges = np.flatnonzero(np.diff(np.concatenate(([False], halted, [False])).astype(np.int8)))
    out = []
    for a, b in zip(edges[::2], edges[1::2]):  # halted on ticks a .. b-1
        moving = np.flatnonzero(speed[a:b] >= rest_speed)
        k = a if moving.size == 0 else a + moving[-1] + 1
        rest = float(t[k]) if k < b else None
        out.append(Halt(
            start=float(t[a]),
            end=float(t[b]) if b < t.size else None,
            rest=rest,
            time_to_rest=None if rest is None else rest - float(t[a]),
            speed_at_start=float(speed[a]),
        ))
    return out


def stopping_time(robot, config, q, dq, q_v, rest_speed: float = REST_SPEED, horizon: float = 5.0) -> float | None:
    """The controller model's prediction of how long PD+g takes to bring the arm to rest
    from ``q``, ``dq`` with ``q_v`` frozen (what Δ = 0 does): the DSM's own closed-loop
    rollout, run for ``horizon`` s.

    Args:
        robot: the controller's model.
        config: an ``erg.Config`` (its gains and prediction step).
        q, dq, q_v: (nq,) the state and the frozen reference when Δ reached 0.
        rest_speed: at rest when every |q̇_i| stays below it, rad/s.
        horizon: how far to predict, s.

    Returns:
        The time (s) from which every predicted joint speed stays below ``rest_speed``,
        or None if the prediction has not come to rest within ``horizon``.
    """
    rollout = DynamicSafetyMargin(robot, None, config.updated({"prediction": {"horizon": horizon}}))
    t, _, dq_pred, _ = rollout.predict(q, dq, q_v)
    moving = np.flatnonzero(np.abs(dq_pred).max(axis=1) >= rest_speed)
    if moving.size == 0:
        return 0.0
    return float(t[moving[-1] + 1]) if moving[-1] + 1 < t.size else None


def halt_metrics(log: Mapping[str, np.ndarray], robot, config, rest_speed: float = REST_SPEED) -> dict:
    """JSON-ready summary of the halts of a simulation log (``t``, ``q``, ``dq``,
    ``q_v``, ``delta``).

    Args:
        log: the per-tick arrays of ``erg.sim.simulate``.
        robot, config: the controller's model and configuration, for the predicted
            stopping time (:func:`stopping_time`) of each halt.
        rest_speed: at rest when every |q̇_i| is below it, rad/s.

    Returns:
        ``count``; ``rest_speed`` (rad/s); ``max_time_to_rest`` (s, measured, over the
        halts in which the arm came to rest; None if none did); ``resumed_moving``
        (halts that ended, Δ > 0 again, before the arm was at rest); ``never_at_rest``
        (a final halt in which the arm was still moving at the end: 0 unless the run
        ended too soon); ``halts``: every halt of at least 10 ms as a dict of
        :class:`Halt` plus ``predicted_time_to_rest`` (s, the model's, from the state
        when Δ reached 0).
    """
    t = log["t"]
    found = halts(t, log["dq"], log["delta"], rest_speed)
    rested = [h.time_to_rest for h in found if h.time_to_rest is not None]
    listed = []
    for h in found:
        if (h.end if h.end is not None else float(t[-1])) - h.start < 0.01:
            continue
        k = int(np.searchsorted(t, h.start))
        predicted = stopping_time(robot, config, log["q"][k], log["dq"][k], log["q_v"][k], rest_speed)
        listed.append({**asdict(h), "predicted_time_to_rest": predicted})
    return {
        "count": len(found),
        "rest_speed": rest_speed,
        "max_time_to_rest": max(rested) if rested else None,
        "resumed_moving": sum(h.rest is None and h.end is not None for h in found),
        "never_at_rest": sum(h.rest is None and h.end is None for h in found),
        "halts": listed,
    }


# --------------------------------------------------------------------------
# Margins and targets
# --------------------------------------------------------------------------


def _margins(scenario: Scenario, robot, log: dict[str, np.ndarray]) -> dict[str, tuple[np.ndarray, str]]:
    """Per class: the hard-limit margin at every tick (N,), in the class's unit
    (negative: violated), and a description of the limit."""
    tau, q, dq = log["tau"], log["q"], log["dq"]
    ee = scenario.config.ee_speed
    return {
        "torque": (
            np.minimum(robot.tau_max - tau, tau - robot.tau_min).min(axis=1),
            "tau_min..tau_max (commanded torque)",
        ),
        "joint_position": (np.minimum(robot.q_max - q, q - robot.q_min).min(axis=1), "q_min..q_max"),
        "joint_speed": ((robot.dq_max - np.abs(dq)).min(axis=1), "|dq| <= dq_max"),
        "ee_linear_speed": (ee.v_max - log["ee_linear_speed"], f"v_max = {ee.v_max:g} m/s"),
        "ee_angular_speed": (ee.omega_max - log["ee_angular_speed"], f"omega_max = {ee.omega_max:g} rad/s"),
        "obstacles": (log["min_obstacle_distance"], "signed distance >= 0 (people included)"),
        "humans": (log["min_human_distance"], "signed distance >= 0"),
        "self_collision": (log["min_self_distance"], "signed distance >= 0"),
    }


def _target_errors(robot, q: np.ndarray, ref) -> np.ndarray:
    """Error of the configurations ``q`` (N, n) to the reference: (N,) max joint error,
    rad, for a joint target; (N, 2) [position error m, orientation error rad] for a
    pose target."""
    if ref.q is not None:
        return np.abs(q - ref.q).max(axis=1)
    out = np.empty((q.shape[0], 2))
    for k in range(q.shape[0]):
        T = robot.frame_placement(q[k])
        out[k, 0] = np.linalg.norm(ref.pose[:3, 3] - T[:3, 3])
        out[k, 1] = np.linalg.norm(rotation_vector(ref.pose[:3, :3] @ T[:3, :3].T))
    return out


def _entered_for_good(inside: np.ndarray, t: np.ndarray) -> float | None:
    """The time from which ``inside`` (N,) stays true to the end, or None."""
    if inside.size == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(t[0] if outside.size == 0 else t[outside[-1] + 1])


def _target_metrics(scenario: Scenario, robot, log: dict[str, np.ndarray]) -> dict[str, Any]:
    """Whether the expected target is reached (or, for "approximation", the arm settles
    near it at an admissible configuration), and when, within the target's window:
    from its time to the next reference's (or the end)."""
    exp = scenario.expect
    ref = scenario.references[exp.target]
    t = log["t"]
    end = scenario.references[exp.target + 1].time if exp.target + 1 < len(scenario.references) else np.inf
    window = (t >= ref.time - 0.5 * DT) & (t < end - 0.5 * DT)
    q, tw = log["q"][window], t[window]
    out: dict[str, Any] = {
        "outcome": exp.outcome,
        "target": exp.target,
        "kind": "q" if ref.q is not None else "pose",
        "time_set": ref.time,
    }
    if tw.size == 0:  # the run ended before the target was set
        out.update(reached=False, reached_time=None, error=None, met=False)
        return out

    errors = _target_errors(robot, q, ref)
    if ref.q is not None:
        inside = errors <= exp.tolerance
        out["error"] = float(errors[-1])
        out["tolerance"] = exp.tolerance
    else:
        inside = (errors[:, 0] <= exp.position_tolerance) & (errors[:, 1] <= exp.orientation_tolerance)
        out["error"] = {"position": float(errors[-1, 0]), "orientation": float(errors[-1, 1])}
        out["tolerance"] = {"position": exp.position_tolerance, "orientation": exp.orientation_tolerance}
    out["reached_time"] = _entered_for_good(inside, tw)
    out["reached"] = out["reached_time"] is not None
    if exp.outcome == "reach":
        out["met"] = out["reached"]
        return out
    # Approximation: the arm comes to rest (within the tolerance band around where it
    # ends) for the last SETTLE_HOLD s, away from the inadmissible target.
    band = np.abs(q - q[-1]).max(axis=1) <= exp.tolerance
    settled = _entered_for_good(band, tw)
    out["settled_time"] = settled
    out["settled"] = bool(settled is not None and tw[-1] - settled >= SETTLE_HOLD - DT)
    out["met"] = out["settled"] and not out["reached"]
    return out


def run_metrics(scenario: Scenario, robot, log: dict[str, np.ndarray]) -> dict[str, Any]:
    """The metrics of a run (``metrics.json``).

    Args:
        scenario: what was run (its limits, expectation and references).
        robot: the controller's model (the hard limits, the kinematics).
        log: the per-tick arrays of ``erg.sim.simulate`` (``erg.sim.TickLog.arrays``).

    Returns:
        JSON-ready: ``scenario``, ``source``, ``engine``, ``duration``, ``ticks``;
        ``classes`` (per class: unit, limit, worst margin and when, violations and the
        first one); ``violations`` (total); ``target`` (reached / settled and when);
        ``step_time`` (s: median, p99, max); ``limiting`` (fraction of ticks each class
        limited Δ); ``halts`` (:func:`halt_metrics`).
    """
    t = log["t"]
    classes = {}
    for name, (margin, limit) in _margins(scenario, robot, log).items():
        k = int(np.argmin(margin))
        bad = np.flatnonzero(margin < 0.0)
        # An empty scene has no obstacle margin at all (inf): reported as None.
        finite = bool(np.isfinite(margin[k]))
        classes[name] = {
            "unit": CLASSES[name],
            "limit": limit,
            "worst_margin": float(margin[k]) if finite else None,
            "worst_time": float(t[k]) if finite else None,
            "violations": int(bad.size),
            "first_violation": float(t[bad[0]]) if bad.size else None,
        }
    names = list(log["class_names"])
    counts = np.bincount(log["limiting"], minlength=len(names)) / max(t.size, 1)
    step = log["step_time"]
    return {
        "scenario": scenario.name,
        "source": str(scenario.source),
        "engine": scenario.plant.get("engine", "pinocchio"),
        "duration": scenario.duration,
        "ticks": int(t.size),
        "classes": classes,
        "violations": sum(c["violations"] for c in classes.values()),
        "target": _target_metrics(scenario, robot, log),
        "step_time": {
            "median": float(np.median(step)),
            "p99": float(np.percentile(step, 99)),
            "max": float(step.max()),
        },
        "limiting": {str(name): float(c) for name, c in zip(names, counts) if c > 0},
        "halts": halt_metrics(log, robot, scenario.config),
    }
