"""Closed-loop simulation: the arm under the governor, at 1 kHz.

Each control tick of ``DT`` = 1 ms, at time ``t = k·DT``:

1. the scripted references due by ``t`` are given to the governor (``set_target`` or
   ``set_target_pose``: the kinematic inversion runs here, outside the timed part);
2. every scripted obstacle is moved to its place at ``t`` (``scene.update``), every
   person to their key points at ``t`` (``scene.update_human``);
3. the controller reads the measured state (noisy, delayed: ``Plant.measure``) and runs
   ``gov.step`` then ``gov.torque`` — the timed part, what a real 1 kHz loop pays;
4. the true state at ``t`` is logged with the commanded torque, and the plant
   (``erg.plant.panda``: Pinocchio, or MuJoCo with ``[plant] engine = "mujoco"``, with
   the scenario's model mismatch) advances one tick under it, clipped to the actuator
   limits.

The metrics (``erg.metrics``) judge the true state and the commanded torque against the
hard limits (not the governor's δ margins): a violation is a strict exceedance. Distances are erg's
own evaluation (``robot.min_distance`` / ``min_self_distance``); the governor's tests
cross-check them with coal.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .governor import Governor
from .human import min_human_distance
from .metrics import CLASSES, DT, run_metrics
from .scenarios import Scenario

__all__ = ["CLASSES", "DT", "MAX_TORQUE_RATE", "FrankaCommand", "SimResult", "TickLog", "control_loop",
           "franka_command", "scripted_motion", "simulate"]

#: libfranka's bound on the rate of a torque command, N·m/s per joint.
MAX_TORQUE_RATE = 1000.0


@dataclass
class SimResult:
    """Outcome of :func:`simulate`.

    Attributes:
        scenario: what was run.
        log: per-tick arrays (N ticks; see :func:`simulate`).
        metrics: JSON-ready summary: ``classes`` (per class: unit, limit, worst margin
            and when, violations and the first one), ``violations`` (total),
            ``target`` (reached / settled and when), ``step_time`` (s), ``limiting``
            (fraction of ticks each class limited Δ), ``halts`` (the stretches of
            Δ = 0 and the time to rest, ``erg.metrics.halt_metrics``); on the MuJoCo
            plant also ``mujoco_distances``, MuJoCo's own distances to the obstacles and
            people (``erg.mujoco_plant.distance_metrics``).
    """

    scenario: Scenario
    log: dict[str, np.ndarray]
    metrics: dict[str, Any]

    @property
    def violations(self) -> int:
        """Total number of ticks with a violated hard limit, summed over the classes."""
        return self.metrics["violations"]

    def save(self, out_dir: str | Path) -> list[Path]:
        """Write ``metrics.json`` and the full log ``log.npz`` to ``out_dir`` (created)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        metrics = out / "metrics.json"
        metrics.write_text(json.dumps(self.metrics, indent=2) + "\n", encoding="utf-8")
        log = out / "log.npz"
        np.savez_compressed(log, **self.log)
        return [metrics, log]


def simulate(scenario: Scenario, progress: Callable[[int, int], None] | None = None, *,
             franka: bool = False) -> SimResult:
    """Run ``scenario`` for its duration at 1 kHz.

    Args:
        scenario: a loaded scenario (``erg.scenarios.load``).
        progress: called as ``progress(ticks_done, ticks_total)`` about every 1 %.
        franka: command the plant as ``erg.franka`` commands a Franka (:class:`FrankaCommand`:
            a zero first command, the torque rate limited), the simulation ``erg run``
            reproduces; otherwise the PD+g torque is applied as it is.

    Returns:
        A :class:`SimResult`. Its ``log`` holds, for N ticks (n = number of joints):
        ``t`` (N,) s; ``q``, ``dq`` (N, n) true state, rad, rad/s; ``q_v``, ``q_r``
        (N, n) applied and target reference after the tick's step, rad; ``tau``,
        ``tau_applied`` (N, n) the PD+g command before ``gov.torque``'s clip to the
        limits (what the DSM is to keep in range) and the applied torque, N·m; ``delta``
        (N,) Δ, rad/s; ``delta_classes`` (N, C) every Δ_c, in the order of
        ``class_names`` (C,); ``limiting`` (N,) index into ``class_names`` of the class
        that limited Δ; ``min_obstacle_distance`` (people included),
        ``min_human_distance`` (people only, inf without), ``min_self_distance`` (N,) m;
        ``ee_position`` (N, 3) m; ``ee_linear_speed`` (N,) m/s; ``ee_angular_speed``
        (N,) rad/s; ``step_time`` (N,) s, wall time of ``gov.step`` + ``gov.torque``.
    """
    robot = scenario.build_robot()
    plant = scenario.build_plant()
    scene, ids = scenario.build_scene()
    gov = Governor(robot, scene, scenario.config)
    gov.detour.replayable = True  # simulated time: plans arrive at the same tick every run
    plant.reset(scenario.initial_q)
    gov.reset(scenario.initial_q)
    log = TickLog(int(round(scenario.duration / DT)), robot.nq)
    arm = FrankaCommand(plant, robot) if franka else plant
    control_loop(scenario, gov, scene, ids, arm, log, progress)
    log = log.arrays()
    metrics = run_metrics(scenario, robot, log)
    if metrics["engine"] == "mujoco":  # collision truth from the other engine, beside erg's
        from .mujoco_plant import distance_metrics

        metrics["mujoco_distances"] = distance_metrics(scenario, log)
    return SimResult(scenario, log, metrics)


# --------------------------------------------------------------------------
# The control loop, shared by the simulation and the real arm (erg.franka)
# --------------------------------------------------------------------------


class TickLog:
    """The per-tick arrays of :func:`control_loop` (see :func:`simulate` for the keys),
    preallocated for ``n_ticks``; :meth:`arrays` returns the ticks done, so that a loop
    stopped early (an error, Ctrl-C) still leaves its log.

    Args:
        n_ticks: capacity, ticks.
        nq: number of joints.
        deadline: also keep ``deadline_miss`` (N,) bool, the ticks whose command was
            not sent because the deadline had passed, and ``held`` (N,) bool, the ticks
            that only commanded PD+g on the held ``q_v`` (the tick after a miss).
    """

    def __init__(self, n_ticks: int, nq: int, deadline: bool = False):
        self.ticks = 0
        self.columns: dict[str, np.ndarray] = {
            "t": np.arange(n_ticks) * DT,
            **{k: np.empty((n_ticks, nq)) for k in ("q", "dq", "q_v", "q_r", "tau", "tau_applied")},
            **{k: np.empty(n_ticks) for k in ("delta", "min_obstacle_distance", "min_human_distance",
                                              "min_self_distance", "ee_linear_speed", "ee_angular_speed",
                                              "step_time")},
            "ee_position": np.empty((n_ticks, 3)),
            "limiting": np.empty(n_ticks, dtype=np.int64),
        }
        if deadline:
            self.columns["deadline_miss"] = np.zeros(n_ticks, dtype=bool)
            self.columns["held"] = np.zeros(n_ticks, dtype=bool)
        self.class_names: list[str] = []
        self.delta_classes: list[list[float]] = []

    @property
    def capacity(self) -> int:
        return self.columns["t"].size

    def arrays(self) -> dict[str, np.ndarray]:
        """The log of the ticks done, with ``delta_classes`` and ``class_names``."""
        n = self.ticks
        log = {k: v[:n] for k, v in self.columns.items()}
        log["delta_classes"] = np.array(self.delta_classes).reshape(n, len(self.class_names))
        log["class_names"] = np.array(self.class_names)
        return log


def franka_command(tau: np.ndarray, g: np.ndarray, last_sent: np.ndarray, tau_max: np.ndarray) -> np.ndarray:
    """What a Franka is sent for the PD+g torque ``tau`` (nq,) N·m: the part on top of
    the gravity ``g`` (the robot adds its own), at most ``MAX_TORQUE_RATE``·DT per joint
    from ``last_sent`` (the robot answers a faster one with a reflex) and kept so that the
    total stays within ±``tau_max``."""
    rate = MAX_TORQUE_RATE * DT
    cmd = np.clip(np.asarray(tau, dtype=np.float64) - g, last_sent - rate, last_sent + rate)
    return np.clip(cmd, -tau_max - g, tau_max - g)


class FrankaCommand:
    """A simulated plant commanded through :func:`franka_command`, as ``erg.franka.FrankaArm``
    commands the arm: from a zero command at the start, gravity from the controller's
    ``model`` at the measured state. Where a stiff PD asks for more than 1 N·m a tick,
    the arm lags the plain simulation; this one it does not.

    Args:
        plant: the simulated arm (``erg.plant.Plant``), reset.
        model: the controller's ``erg.Robot``.
    """

    def __init__(self, plant, model):
        self.plant, self.model = plant, model
        self.tau_max = np.asarray(model.tau_max, dtype=np.float64)
        self._last_sent = np.zeros(model.nq)
        self._q = None

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        q, dq = self.plant.measure()
        self._q = q.copy()
        return q, dq

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.plant.state

    @property
    def last_tau_applied(self) -> np.ndarray:
        return self.plant.last_tau_applied

    def step(self, tau) -> None:
        g = self.model.gravity(self._q)
        self._last_sent = franka_command(tau, g, self._last_sent, self.tau_max)
        self.plant.step(self._last_sent + g)


def scripted_motion(scenario: Scenario, scene, ids: list[int]) -> Callable[[float], None]:
    """A function of the time ``t`` (s) that moves the scenario's scripted obstacles and
    people in ``scene`` (``ids``: as in :func:`control_loop`) to where they are at ``t``."""
    moving = [(oid, ob) for oid, ob in zip(ids, scenario.obstacles) if ob.motion is not None]
    people = list(zip(scene.human_ids, scenario.humans))

    def place(t: float) -> None:
        for oid, ob in moving:
            args = ob.scene_args(t)
            scene.update(oid, **{name: args[name] for name in ob.motion.values})
        for hid, person in people:
            scene.update_human(hid, person.keypoints_at(t))

    return place


def control_loop(scenario: Scenario, gov: Governor, scene, ids: list[int], arm, log: TickLog,
                 progress: Callable[[int, int], None] | None = None, *,
                 deadline: Callable[[], bool] | None = None,
                 feed: Callable[[Any], None] | None = None) -> None:
    """Run ``log.capacity`` control ticks of ``scenario`` on ``arm``: the one place where
    ``gov.step`` and ``gov.torque`` are called per tick, for the simulation and the real arm.

    ``arm`` is read and commanded as an ``erg.plant.Plant`` is: ``measure()`` (the state
    the controller sees), ``state`` (the state logged), ``step(tau)`` (apply the PD+g
    torque for one tick) and ``last_tau_applied``; ``erg.franka.FrankaArm`` is the other.

    Args:
        scenario: its references and scripted obstacle and people motions are played
            at ``t = k·DT``.
        gov: reset at the arm's current configuration; ``scene``, ``ids``: its scene
            and the scenario's obstacle ids in it (``Scenario.build_scene``).
        arm: the plant or the real arm.
        log: filled tick by tick (``log.ticks`` counts the ticks done).
        progress: as in :func:`simulate`.
        deadline: called after ``gov.torque``; True means the state the command was
            computed from is too old to send it: the command is dropped, ``q_v`` is held
            at its value before the step (``gov.undo_step``) and ``deadline_miss`` is set
            for the tick. The tick after a miss does not step: it sends PD+g on the held
            ``q_v`` (``gov.torque`` alone, microseconds), so that the robot does not hold
            a stale command for a second cycle, and sets ``held``; the info logged for it
            is the last step's.
        feed: called as ``feed(scene)`` after the scripted motions, to apply positions
            of obstacles and people that other threads have posted (``erg.franka.SceneFeed``).
    """
    robot = gov.robot
    place_scripted = scripted_motion(scenario, scene, ids)
    refs = list(scenario.references)
    n_ticks = log.capacity
    report_every = max(1, n_ticks // 100)
    col = log.columns

    for k in range(n_ticks):
        t = k * DT
        # Half a tick of slack: a reference written at 1.0 s applies at tick 1000.
        while refs and refs[0].time <= t + 0.5 * DT:
            ref = refs.pop(0)
            if ref.q is not None:
                gov.set_target(ref.q)
            else:
                gov.set_target_pose(ref.pose)
        place_scripted(t)
        if feed is not None:
            feed(scene)

        q_m, dq_m = arm.measure()
        t0 = time.perf_counter()
        hold = deadline is not None and k > 0 and col["deadline_miss"][k - 1]
        q_v = gov.q_v if hold else gov.step(q_m, dq_m, DT)
        tau = gov.torque(q_m, dq_m)
        col["step_time"][k] = time.perf_counter() - t0
        info = gov.info

        q, dq = arm.state
        if deadline is not None and deadline():
            # Too late to send: hold q_v (the target and any detour stay).
            if not hold:
                gov.undo_step()
                q_v = gov.q_v
            col["deadline_miss"][k] = True
        else:
            arm.step(tau)
            if hold:
                col["held"][k] = True

        if not log.class_names:
            log.class_names = list(info["classes"])
        log.delta_classes.append([info["classes"][c] for c in log.class_names])
        col["limiting"][k] = log.class_names.index(info["limiting_class"])
        col["delta"][k] = info["delta"]
        col["q"][k], col["dq"][k], col["q_v"][k], col["q_r"][k], col["tau"][k] = q, dq, q_v, gov.q_r, tau + gov.torque_clipped
        col["min_obstacle_distance"][k] = robot.min_distance(q, scene)
        col["min_human_distance"][k] = min_human_distance(robot, q, scene)
        col["min_self_distance"][k] = robot.min_self_distance(q)
        col["ee_position"][k] = robot.frame_placement(q)[:3, 3]
        twist = robot.frame_jacobian(q) @ dq
        col["ee_linear_speed"][k] = np.linalg.norm(twist[:3])
        col["ee_angular_speed"][k] = np.linalg.norm(twist[3:])
        col["tau_applied"][k] = arm.last_tau_applied
        log.ticks = k + 1
        if progress is not None and ((k + 1) % report_every == 0 or k + 1 == n_ticks):
            progress(k + 1, n_ticks)
