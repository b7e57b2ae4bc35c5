"""Kinematic inversion: a Cartesian end-effector pose to a joint configuration.

docs/method.md §11 (Kinematic inversion). ``x_e,r`` (a 4×4 world pose of a
robot frame) becomes ``q_r`` by damped-least-squares closed-loop inverse
kinematics on the Rust kinematics (``robot.frame_placement`` and
``robot.frame_jacobian``):

- 6-D error ``e = [p_target − p; log(R_target R(q)ᵀ)]``: position in metres and
  the rotation vector of the remaining rotation in world axes (radians), the
  same axes and reference point as the frame Jacobian's rows ``[v; ω]``.
- Weighted task: ``W = diag(1, 1, 1, w, w, w)`` with ``w = orientation_weight``
  (m/rad) so that metres and radians are commensurable; ``‖W e‖`` is the error
  that "closest configuration" minimises for unreachable poses.
- Adaptive damping ``λ² = (damping·‖W e‖)² + λ_s²``: large steps far from the
  target are damped, and ``λ_s²`` grows from 0 to ``singular_damping²`` as the
  smallest singular value of ``W J`` falls below ``singular_threshold``.
- Null space of the task (exact projector from the SVD, so the secondary motion
  never changes the pose to first order): a posture attraction plus a
  joint-limit avoidance push. The default posture is ``q0``, the start (for
  the governor, the current ``q_v``): of the many configurations reaching the
  pose, the one nearest where the arm already is.
- Joint ranges: every iterate lies in ``[q_min + margin, q_max − margin]``. A
  joint whose step would leave the range is locked at its bound for that
  iteration (its Jacobian column removed) and the step recomputed, so the other
  joints take over the task instead of the iteration stalling against a clip.
- Step-size limit ``max_step`` (rad, infinity norm) per iteration.
- Local minima (the Panda's joint limits split the configurations reaching a
  pose into separate branches): a descent that stalls is restarted from the
  middle of the ranges, then from seeded random configurations; the closest
  result over all descents is returned.

It runs outside the real-time loop (``Governor.set_target_pose``); one solve
takes a few milliseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._checks import joint_vector

__all__ = ["IKResult", "rotation_vector", "solve_ik", "validate_pose"]

# Rigid-transform tolerance on the input pose (orthonormality, det, last row).
_POSE_TOL = 1e-6
# Passes of "lock the joints the step would push out of range, recompute".
_LOCK_PASSES = 3


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`solve_ik`.

    Attributes:
        q: (nq,) joint configuration, rad (m for prismatic joints); within the
            joint ranges shrunk by the margin. The solution if ``reached``,
            else the configuration with the smallest weighted pose error found.
        reached: whether the pose is reached to the tolerances.
        position_error: ‖p_target − p(q)‖, m.
        orientation_error: angle of R_target R(q)ᵀ, rad.
        iterations: number of iterations run.
        message: human-readable outcome; says when the pose is unreachable.
    """

    q: np.ndarray
    reached: bool
    position_error: float
    orientation_error: float
    iterations: int
    message: str


def validate_pose(pose) -> np.ndarray:
    """Check that ``pose`` is a rigid transform and return it as float64 (4, 4).

    Args:
        pose: (4, 4) homogeneous transform; rotation part orthonormal with
            det +1 and last row [0, 0, 0, 1], each within 1e-6.

    Returns:
        (4, 4) float64 copy with the rotation part projected onto the nearest
        rotation matrix, so the 1e-6 slack does not bias the orientation error.

    Raises:
        ValueError: naming the problem.
    """
    try:
        T = np.array(pose, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"pose must be a (4, 4) array of numbers: {exc}") from None
    if T.shape != (4, 4):
        raise ValueError(f"pose must have shape (4, 4), got {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError("pose contains NaN or infinite entries")
    if np.max(np.abs(T[3] - (0.0, 0.0, 0.0, 1.0))) > _POSE_TOL:
        raise ValueError(f"pose last row must be [0, 0, 0, 1], got {T[3].tolist()}")
    R = T[:3, :3]
    ortho = np.max(np.abs(R.T @ R - np.eye(3)))
    if ortho > _POSE_TOL:
        raise ValueError(f"pose rotation part is not orthonormal (max |RᵀR − I| = {ortho:.2e})")
    det = np.linalg.det(R)
    if abs(det - 1.0) > _POSE_TOL:
        raise ValueError(f"pose rotation part must have det +1, got {det:.6f}")
    U, _, Vt = np.linalg.svd(R)
    T[:3, :3] = U @ Vt
    T[3] = (0.0, 0.0, 0.0, 1.0)
    return T


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of a rotation matrix (3, 3), rad; robust at 0 and π."""
    w = np.array((R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]))  # 2 sin θ · axis
    cos = min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0, -1.0), 1.0)
    theta = math.acos(cos)
    if theta < 1e-6:
        # θ / (2 sin θ) → 1/2 (1 + θ²/6): no division by a vanishing sine.
        return 0.5 * (1.0 + theta * theta / 6.0) * w
    if theta > math.pi - 1e-3:
        # sin θ ≈ 0 loses the axis in w; read it from the symmetric part
        # (R + Rᵀ)/2 = cos θ I + (1 − cos θ) a aᵀ, sign from w.
        A = ((R + R.T) / 2.0 - cos * np.eye(3)) / (1.0 - cos)
        k = int(np.argmax(np.diag(A)))
        axis = A[:, k] / math.sqrt(A[k, k])
        if axis @ w < 0.0:
            axis = -axis
        return theta * axis
    return theta / (2.0 * math.sin(theta)) * w


def _norm3(v: np.ndarray) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


@dataclass
class _Run:
    """Outcome of one descent from one start."""

    q: np.ndarray  # (nq,) final iterate if reached, else the best one
    e: np.ndarray  # (6,) pose error at q: [position (m); rotation vector (rad)]
    cost: float  # ‖W e‖ at q
    reached: bool
    iterations: int


class _Solver:
    """One IK problem: target, frame, ranges, settings; descends from a start."""

    def __init__(self, robot, target, frame, lo, hi, q_post, settings):
        self.robot, self.frame, self.lo, self.hi, self.q_post = robot, frame, lo, hi, q_post
        self.p_t, self.R_t = target[:3, 3], target[:3, :3]
        self.s = settings
        w = settings["orientation_weight"]
        self.weights = np.array((1.0, 1.0, 1.0, w, w, w))

    def error(self, q: np.ndarray) -> np.ndarray:
        T = self.robot.frame_placement(q, self.frame)
        return np.concatenate((self.p_t - T[:3, 3], rotation_vector(self.R_t @ T[:3, :3].T)))

    def pose_ok(self, e: np.ndarray) -> bool:
        return _norm3(e[:3]) <= self.s["position_tol"] and _norm3(e[3:]) <= self.s["orientation_tol"]

    def step(self, q: np.ndarray, ew: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One DLS step from q for the weighted error ew (6,).

        Returns:
            (q_new, dq_null): the next iterate (nq,), in range, and the
            null-space part of the step (nq,), rad.
        """
        s, lo, hi = self.s, self.lo, self.hi
        J = self.weights[:, None] * self.robot.frame_jacobian(q, self.frame)
        # Secondary task: posture attraction plus a push off the limits that
        # grows linearly to limit_gain across the last limit_zone of the range.
        zone = s["limit_zone"]
        push = np.maximum(zone - (q - lo), 0.0) - np.maximum(zone - (hi - q), 0.0)
        z = s["posture_gain"] * (self.q_post - q) + (s["limit_gain"] / zone) * push
        lam2_error = (s["damping"] * math.sqrt(ew @ ew)) ** 2
        threshold = s["singular_threshold"]

        locked = np.zeros(q.size, dtype=bool)
        for _ in range(_LOCK_PASSES):
            Jl = np.where(locked, 0.0, J)
            U, sv, Vt = np.linalg.svd(Jl)
            lam2 = lam2_error
            if sv[-1] < threshold:
                lam2 += s["singular_damping"] ** 2 * (1.0 - (sv[-1] / threshold) ** 2)
            m = sv.size
            dq_task = Vt[:m].T @ (sv / (sv * sv + lam2) * (U.T @ ew))
            # Exact projector on the kernel of Jl. A locked joint's axis lies in
            # that kernel and has z = 0 there, so the null step leaves it alone.
            rank = int(np.count_nonzero(sv > 1e-9 * max(sv[0], 1e-12)))
            null = Vt[rank:]
            dq_null = null.T @ (null @ np.where(locked, 0.0, z))
            dq = dq_task + dq_null
            peak = np.max(np.abs(dq))
            if peak > s["max_step"]:
                scale = s["max_step"] / peak
                dq *= scale
                dq_null *= scale
            q_new = q + dq
            leaving = ((q_new < lo) & (dq < 0.0)) | ((q_new > hi) & (dq > 0.0))
            if not np.any(leaving & ~locked):
                break
            locked |= leaving
        return np.clip(q_new, lo, hi), dq_null

    def descend(self, q: np.ndarray, max_iterations: int) -> _Run:
        """Iterate from q until the pose is reached and the null step settled,
        the error stalls (a local minimum), or max_iterations."""
        s = self.s
        e = self.error(q)
        cost = math.sqrt((self.weights * e) @ (self.weights * e))
        best = _Run(q, e, cost, False, 0)  # iterations filled in on return
        stall_ref, stall_count = cost, 0
        for it in range(max_iterations):
            ew = self.weights * e
            q_new, dq_null = self.step(q, ew)
            if self.pose_ok(e) and np.max(np.abs(dq_null)) <= s["null_tol"]:
                return _Run(q, e, cost, True, it)
            q = q_new
            e = self.error(q)
            cost = math.sqrt((self.weights * e) @ (self.weights * e))
            if cost < best.cost:
                best = _Run(q, e, cost, False, 0)
            # Stall: less than 1 % progress over stall_iterations iterations
            # while the pose is not reached means a local minimum (often a
            # joint limit in the way); a restart does better than waiting.
            if cost < 0.99 * stall_ref:
                stall_ref, stall_count = cost, 0
            elif not self.pose_ok(e):
                stall_count += 1
                if stall_count >= s["stall_iterations"]:
                    return _Run(best.q, best.e, best.cost, False, it + 1)
        if self.pose_ok(e):
            # The null-space settling was still under way: the pose is reached.
            return _Run(q, e, cost, True, max_iterations)
        return _Run(best.q, best.e, best.cost, False, max_iterations)


def solve_ik(
    robot,
    pose,
    q0,
    *,
    frame: str | None = None,
    posture=None,
    margin: float = 0.0,
    position_tol: float = 1e-5,
    orientation_tol: float = 1e-4,
    max_iterations: int = 200,
    restarts: int = 12,
    seed: int = 0,
    max_step: float = 0.2,
    orientation_weight: float = 0.2,
    damping: float = 0.1,
    singular_threshold: float = 0.02,
    singular_damping: float = 0.02,
    posture_gain: float = 0.3,
    limit_zone: float = 0.1,
    limit_gain: float = 0.05,
    null_tol: float = 1e-4,
    stall_iterations: int = 30,
) -> IKResult:
    """Joint configuration that places ``frame`` at ``pose`` (DLS closed-loop IK).

    Descends from ``q0`` until the pose error is within ``position_tol`` and
    ``orientation_tol`` and the null-space (posture) step has settled below
    ``null_tol``. If that descent stalls in a local minimum (typically a joint
    limit in the way) or hits ``max_iterations``, it restarts from the middle
    of the joint ranges and then from seeded random configurations, up to
    ``restarts`` times; the result is deterministic for a given ``seed``. The
    posture (default ``q0``) still pulls a restarted solution towards ``q0``
    along the pose's self-motion. Never raises for an unreachable pose: it
    returns the closest configuration found (smallest ``‖W e‖``) with
    ``reached=False``.

    Args:
        robot: an ``erg.Robot``.
        pose: (4, 4) target world pose of ``frame`` (a rigid transform).
        q0: (nq,) start configuration, rad; clipped into the shrunk ranges.
        frame: robot frame to place; default the end-effector frame.
        posture: (nq,) preferred configuration for the redundant DOF, rad;
            default ``q0``.
        margin: distance kept from each joint limit, rad, >= 0 (the governor
            passes its static joint-range margin).
        position_tol: success tolerance on the position error, m.
        orientation_tol: success tolerance on the orientation error, rad.
        max_iterations: iteration cap of each descent, >= 1.
        restarts: further descents tried when the first fails, >= 0.
        seed: seed of the random restart configurations.
        max_step: largest joint change per iteration, rad.
        orientation_weight: weight of the orientation error relative to the
            position error, m/rad.
        damping: gain of the error-proportional damping, λ = damping·‖W e‖.
        singular_threshold: smallest singular value of W J (m) below which the
            singularity damping turns on.
        singular_damping: damping at an exact singularity, m.
        posture_gain: fraction of the posture error corrected per iteration
            (in the null space), in (0, 1].
        limit_zone: distance from a (shrunk) joint limit within which the
            avoidance push acts, rad, > 0.
        limit_gain: avoidance push at the limit, rad per iteration.
        null_tol: settling tolerance on the null-space step, rad.
        stall_iterations: iterations without 1 % progress after which a
            descent counts as stuck.

    Returns:
        An :class:`IKResult`; ``iterations`` sums over all descents.

    Raises:
        ValueError: malformed pose (shape, NaN, not a rigid transform), q0 or
            posture of the wrong length or non-finite, unknown frame, margin
            leaving an empty range, or invalid iteration settings.
    """
    target = validate_pose(pose)
    q = joint_vector(q0, robot.nq, "q0")
    if frame is None:
        frame = robot.ee_frame
    elif frame not in robot.frame_names:
        raise ValueError(f"unknown frame {frame!r}")
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
    if restarts < 0:
        raise ValueError(f"restarts must be >= 0, got {restarts}")
    if not margin >= 0.0:
        raise ValueError(f"margin must be >= 0, got {margin}")
    if not limit_zone > 0.0:
        raise ValueError(f"limit_zone must be > 0, got {limit_zone}")
    lo = np.asarray(robot.q_min, dtype=np.float64) + margin
    hi = np.asarray(robot.q_max, dtype=np.float64) - margin
    if np.any(lo > hi):
        raise ValueError(f"margin {margin} leaves an empty range for some joint")
    q = np.clip(q, lo, hi)
    q_post = q.copy() if posture is None else np.clip(joint_vector(posture, robot.nq, "posture"), lo, hi)
    settings = dict(
        position_tol=position_tol, orientation_tol=orientation_tol, max_step=max_step,
        orientation_weight=orientation_weight, damping=damping,
        singular_threshold=singular_threshold, singular_damping=singular_damping,
        posture_gain=posture_gain, limit_zone=limit_zone, limit_gain=limit_gain,
        null_tol=null_tol, stall_iterations=stall_iterations,
    )
    solver = _Solver(robot, target, frame, lo, hi, q_post, settings)

    # Continuous joints have infinite limits: draw their restarts in ±π.
    lo_draw = np.where(np.isfinite(lo), lo, -np.pi)
    hi_draw = np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(seed)
    best = solver.descend(q, max_iterations)
    iterations = best.iterations
    for k in range(restarts):
        if best.reached:
            break
        start = 0.5 * (lo_draw + hi_draw) if k == 0 else rng.uniform(lo_draw, hi_draw)
        run = solver.descend(start, max_iterations)
        iterations += run.iterations
        if run.reached or run.cost < best.cost:
            best = run

    pos_err, ori_err = _norm3(best.e[:3]), _norm3(best.e[3:])
    if best.reached:
        message = f"pose reached in {iterations} iterations"
    else:
        message = (
            f"pose not reached after {iterations} iterations and {restarts} restarts "
            f"(unreachable, or outside the reachable joint ranges): the closest configuration "
            f"found is {pos_err:.4g} m / {ori_err:.4g} rad away"
        )
    return IKResult(best.q.copy(), best.reached, pos_err, ori_err, iterations, message)
