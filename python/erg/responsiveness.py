"""How fast the governed arm reaches its targets, against the time-optimal bound.

The bound is the time-optimal rest-to-rest motion under the joints' speed, acceleration
and jerk limits (``ruckig``, an optional dependency: ``pip install erg[bench]``); no
controller can beat it. The governed arm is simulated on :class:`erg.plant.Plant` at
1 kHz (``gov.step`` + ``gov.torque``, as a real loop), and its time-to-target is the
first time from which ``|q − q_r|∞ < 0.01 rad`` and every joint speed is below
0.05 rad/s until the end of the run.

Used by ``benches/responsiveness.py``, ``benches/tune_defaults.py`` and the reach tests.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "PANDA_ACCELERATION",
    "PANDA_JERK",
    "ARRIVED_POSITION",
    "ARRIVED_SPEED",
    "time_optimal_bound",
    "straight_path_bound",
    "random_targets",
    "Reach",
    "run_to_target",
]

#: Panda joint acceleration limits, rad/s² (Franka's datasheet).
PANDA_ACCELERATION = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)
#: Panda joint jerk limits, rad/s³ (Franka's datasheet).
PANDA_JERK = (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0)
#: Arrived: every joint within this of the target, rad ...
ARRIVED_POSITION = 0.01
#: ... and every joint speed below this, rad/s, from then on.
ARRIVED_SPEED = 0.05


def time_optimal_bound(q0, q1, dq_max, ddq_max=PANDA_ACCELERATION, dddq_max=PANDA_JERK) -> float:
    """Duration of the time-optimal rest-to-rest motion from ``q0`` to ``q1`` (ruckig),
    under per-joint speed, acceleration and jerk limits; s."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    n = len(q0)
    inp = InputParameter(n)
    inp.current_position, inp.target_position = list(map(float, q0)), list(map(float, q1))
    inp.current_velocity = inp.current_acceleration = [0.0] * n
    inp.target_velocity = inp.target_acceleration = [0.0] * n
    inp.max_velocity = list(map(float, dq_max))
    inp.max_acceleration = list(map(float, ddq_max))
    inp.max_jerk = list(map(float, dddq_max))
    traj = Trajectory(n)
    if Ruckig(n).calculate(inp, traj) not in (Result.Working, Result.Finished):
        raise ValueError("ruckig found no trajectory")
    return float(traj.duration)


def straight_path_bound(robot, q0, q1, v_max: float = 1.7, omega_max: float = 2.5, samples: int = 400,
                        ddq_max=PANDA_ACCELERATION) -> float:
    """A lower bound on the duration of any rest-to-rest motion along the straight
    joint-space path from ``q0`` to ``q1`` that keeps every joint speed within
    ``robot.dq_max``, every joint acceleration within ``ddq_max`` (rad/s², None: not
    limited) and the end-effector's speeds within ``v_max`` (m/s) and ``omega_max``
    (rad/s); s.

    The path speed ``ṡ`` (``q = q0 + s·Δq``, ``s ∈ [0, 1]``) is at most
    ``ṡ_max(s) = min(min_i dq_max_i/|Δq_i|, v_max/‖J_v Δq‖, omega_max/‖J_ω Δq‖)`` at the
    ``samples + 1`` grid points, and on a straight path ``q̈ = Δq·s̈``, so ``|s̈| ≤
    a = min_i ddq_max_i/|Δq_i|``. The time-optimal profile under both is the classic
    forward-backward pass on ``u = ṡ²`` (``u`` grows or shrinks by at most ``2·a·h`` per
    interval ``h``, from rest to rest); its duration, ``Σ 2h/(√u_k + √u_k+1)``, is the
    bound (jerk ignored, which only lowers it). The Cartesian limits are what the
    time-optimal joint bound does not see: where the hand must turn far, this bound is the
    larger one and the governed arm (whose free-space path is straight in joint space)
    cannot beat it.
    """
    q0, d = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)
    if not d.any():
        return 0.0
    joint = float(np.max(np.abs(d) / np.asarray(robot.dq_max)))
    slowness = np.empty(samples + 1)
    for k, s in enumerate(np.linspace(0.0, 1.0, samples + 1)):
        twist = robot.frame_jacobian(q0 + s * d) @ d
        slowness[k] = max(joint, math.sqrt(twist[:3] @ twist[:3]) / v_max, math.sqrt(twist[3:] @ twist[3:]) / omega_max)
    h = 1.0 / samples
    u = slowness ** -2.0  # the speed limit, as ṡ²
    if ddq_max is not None:
        moving = d != 0.0  # some joint moves: checked above
        step = 2.0 * h * float(np.min(np.asarray(ddq_max, dtype=float)[moving] / np.abs(d[moving])))
        u[0] = u[-1] = 0.0
        for k in range(samples):
            u[k + 1] = min(u[k + 1], u[k] + step)
        for k in range(samples, 0, -1):
            u[k - 1] = min(u[k - 1], u[k] + step)
    v = np.sqrt(u)
    return float(np.sum(2.0 * h / (v[:-1] + v[1:])))


def random_targets(robot, n: int, seed: int, admissible, margin: float = 0.3) -> list[np.ndarray]:
    """``n`` configurations drawn uniformly in the joint ranges shrunk by ``margin`` (rad)
    that pass ``admissible(q)``, seeded."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.q_min + margin, robot.q_max - margin
    out: list[np.ndarray] = []
    while len(out) < n:
        q = rng.uniform(lo, hi)
        if admissible(q):
            out.append(q)
    return out


@dataclass
class Reach:
    """Outcome of :func:`run_to_target`.

    Attributes:
        time: time-to-target, s (None: not arrived within the run).
        landed: when q_v became q_r exactly (and stayed), s, or None.
        duration: simulated time, s.
        limiting: ticks each class limited Δ while q_v was on its way.
        worst: largest ratio to the hard limit over the run (<= 1: within it), per class:
            ``torque`` (commanded), ``joint_speed``, ``ee_linear``, ``ee_angular``.
        range_margin: smallest distance of q to a joint limit, rad.
        min_distance: smallest robot–obstacle distance of the true state, m (every
            ``distance_stride`` ticks; inf in free space).
        min_self_distance: smallest self-collision distance of the true state, m.
        final_error: ``|q − q_r|∞`` at the end, rad.
        stalled: the run stopped because the governor reported ``info["stalled"]``.
    """

    time: float | None
    landed: float | None
    duration: float
    limiting: Counter = field(default_factory=Counter)
    worst: dict = field(default_factory=dict)
    range_margin: float = math.inf
    min_distance: float = math.inf
    min_self_distance: float = math.inf
    final_error: float = math.inf
    stalled: bool = False

    @property
    def most_limiting(self) -> str:
        """The class that limited Δ on the most ticks while q_v was moving."""
        return self.limiting.most_common(1)[0][0] if self.limiting else "-"

    @property
    def violated(self) -> list[str]:
        """The hard limits exceeded in the run (empty: none)."""
        bad = [k for k, v in self.worst.items() if v > 1.0]
        if self.range_margin < 0.0:
            bad.append("joint_position")
        if self.min_distance < 0.0:
            bad.append("obstacles")
        if self.min_self_distance < 0.0:
            bad.append("self_collision")
        return bad


def run_to_target(gov, plant, q0, q_r=None, *, pose=None, duration: float = 8.0, hold: float = 0.3,
                  distance_stride: int = 10, scene=None, v_max: float = 1.7, omega_max: float = 2.5,
                  stop_on_stall: bool = False) -> Reach:
    """Drive the plant from rest at ``q0`` to ``q_r`` (or the pose, by ``set_target_pose``)
    under the governor and time the arrival.

    The run stops ``hold`` s after the arm has arrived with q_v on q_r, or at ``duration``.
    Limits are judged on the plant's true state (the measured one may be noisy or late)
    and on the commanded torque.

    Args:
        gov: an ``erg.Governor`` (reset here).
        plant: an ``erg.plant.Plant`` (reset here).
        q0: (nq,) start configuration, at rest.
        q_r: (nq,) joint target, or None with ``pose``.
        pose: (4, 4) end-effector target instead of ``q_r``.
        duration: longest simulated time, s.
        hold: how long the arrival must last before the run stops early, s.
        distance_stride: distances of the true state are checked every this many ticks.
        scene: the scene the distances are checked against (default: the governor's).
        v_max, omega_max: the Cartesian speed limits, m/s and rad/s.
        stop_on_stall: stop as soon as the governor reports ``info["stalled"]`` with no
            detour left to try (planning off, or out of plans).
    """
    robot = gov.robot
    dt = plant.dt
    scene = gov.scene if scene is None else scene
    plant.reset(q0)
    gov.detour.replayable = True  # simulated time: a plan arrives at the same tick every run
    gov.reset(q0)
    if pose is None:
        gov.set_target(q_r)
    else:
        gov.set_target_pose(pose)
    q_r = gov.q_r
    tau_max, dq_max = np.asarray(robot.tau_max), np.asarray(robot.dq_max)
    worst = np.zeros(4)
    limiting: Counter = Counter()
    range_margin = min_distance = min_self = math.inf
    arrived = landed = None
    stalled = False
    n = int(round(duration / dt))
    k = 0
    while k < n:
        q_m, dq_m = plant.measure()
        gov.step(q_m, dq_m, dt)
        tau = gov.torque(q_m, dq_m)
        info = gov.info
        if not info["at_target"]:
            limiting[info["limiting_class"]] += 1
            landed = None
        elif landed is None:
            landed = k * dt
        q, dq = plant.state
        twist = robot.frame_jacobian(q) @ dq
        worst = np.maximum(worst, (np.max(np.abs(tau) / tau_max), np.max(np.abs(dq) / dq_max),
                                   math.sqrt(twist[:3] @ twist[:3]) / v_max,
                                   math.sqrt(twist[3:] @ twist[3:]) / omega_max))
        range_margin = min(range_margin, float(np.min(np.minimum(q - robot.q_min, robot.q_max - q))))
        if k % distance_stride == 0:
            if scene is not None:
                min_distance = min(min_distance, robot.min_distance(q, scene))
            min_self = min(min_self, robot.min_self_distance(q))
        inside = np.max(np.abs(q - q_r)) < ARRIVED_POSITION and np.max(np.abs(dq)) < ARRIVED_SPEED
        if not inside:
            arrived = None
        elif arrived is None:
            arrived = k * dt
        plant.step(tau)
        k += 1
        if arrived is not None and landed is not None and k * dt - max(arrived, landed) >= hold:
            break
        if stop_on_stall and info["stalled"] and gov.detour.state in ("off", "failed"):
            stalled = True
            break
    q, _ = plant.state
    names = ("torque", "joint_speed", "ee_linear", "ee_angular")
    return Reach(arrived, landed, k * dt, limiting, dict(zip(names, worst.tolist())), range_margin,
                 min_distance, min_self, float(np.max(np.abs(q - q_r))), stalled)
