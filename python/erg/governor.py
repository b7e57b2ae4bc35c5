"""The Explicit Reference Governor: navigation field × dynamic safety margin (docs/method.md §3).

``q̇_v = Δ(q, q̇, q_v) · ρ(q_v, q_r)``, integrated once per control tick, feeding a PD+g
controller ``τ = K_P (q_v − q) − K_D q̇ + g(q)`` with the same gains the DSM predicts with.
A typical 1 kHz loop::

    gov = erg.Governor(robot, scene, config)
    gov.reset(q)
    gov.set_target(q_r)                   # or gov.set_target_pose(pose)
    while running:
        q, dq = measure()
        gov.step(q, dq, 1e-3)
        send(gov.torque(q, dq))

Long ticks and large errors are safe by construction: a step longer than
``config.governor.dt_max`` moves ``q_v`` as a step of ``dt_max`` would, and the torque
is clipped to the robot's ``±tau_max``; both are reported.

Threads: one thread steps a governor; any other thread may change its scene meanwhile
(``scene.update``, ``update_human``, ``add_*``, ``remove``), at any rate. Scene calls
are never refused, and a step never waits for one for longer than the copy of a single
change (well under a microsecond): each step first copies the scene (into memory kept
from the last step), and its navigation field and its DSM both read that copy. A step
thus sees every scene change that returned before it started and none that started
after; a change made during a step is seen by the next one.
"""

from __future__ import annotations

import math
import numbers
import time
import warnings
from typing import Any

import numpy as np

from . import _core, ik
from ._checks import joint_vector
from .config import Config
from .dsm import DynamicSafetyMargin
from .navigation import NavigationField
from .planner import Detour

__all__ = ["Governor"]

# Stall detection (``info["stalled"]``): q_v has moved less than STALL_MOTION (rad, infinity
# norm) for STALL_TIME (s) while short of an admissible target. 0.5 s is several times the
# closed loop's settling time constants, so a reference merely waiting for the arm to
# catch up does not count.
STALL_TIME = 0.5
STALL_MOTION = 1e-3


class Governor:
    """Filters a target ``q_r`` into an applied reference ``q_v`` that the PD+g loop can
    track without violating any constraint (torque, joint range, joint and end-effector
    speed, obstacles, humans, self-collision).

    Args:
        robot: the controller's model, an ``erg.Robot``.
        scene: an ``erg.Scene`` (copied at the start of every step, so obstacles may
            move, also from another thread: see the module's "Threads"), or None for
            free space.
        config: an ``erg.Config`` (default: Panda defaults); a copy is kept.

    Attributes:
        q_v: (nq,) applied reference, rad (a copy).
        q_r: (nq,) target, rad (a copy).
        info: details of the last :meth:`step`: ``ok`` (True), ``dt_used`` (s, the
            step's dt clamped to ``config.governor.dt_max``), ``dt_clamped`` (whether it
            was), ``delta`` (Δ, rad/s), ``step_scale`` (the fraction of the step
            ``dt·Δ·ρ`` taken: below 1 where it would have spent more than the DSM's torque
            margin, docs/method.md §3.3), ``rho`` (nq,),
            ``rho_parts`` (attraction, joint_range, repulsion, circulation: (nq,) each),
            ``rho_scale`` (σ, the factor ρ is the parts' sum times: see
            :func:`erg.navigation.speed_scale`), ``classes`` (Δ_c per class), ``limiting_class``, ``limiting_sample``,
            ``limiting_pair``, ``active_pairs``, ``min_distance`` (m, at q_v),
            ``at_target`` (q_v == q_r exactly), ``target_admissible`` (q_r at least δ
            from every joint limit, obstacle and self pair when it was set),
            ``stalled`` (q_v has moved less than ``STALL_MOTION`` for ``STALL_TIME``
            while short of an admissible target: the field is stuck, e.g. in a local
            minimum or a halt), ``compute_time`` (s, the whole step), ``dsm_time`` (s) and
            ``dsm_share`` (its fraction of the step); and after :meth:`set_target_pose`,
            ``ik`` (the :class:`erg.ik.IKResult`). Built when first read after a step
            (the real-time path only keeps what it is made of). After a step whose
            evaluation raised: ``{"ok": False, "error": "<type>: <message>",
            "compute_time": s}`` (and ``q_v`` did not move); after :meth:`reset`: ``{}``.
            Bad input leaves it as it was.
        torque_clipped: (nq,) N·m, what the clip to ``±tau_max`` removed from each
            joint's PD+g command at the last :meth:`torque` (0 where it was in range, so
            ``.any()`` says whether it clipped; a copy).
        last_ik: the last :class:`erg.ik.IKResult`, or None.
        detour: the :class:`erg.planner.Detour` that plans around what the field cannot
            escape (``[planner]``; its ``state`` says whether a path is being followed).
    """

    def __init__(self, robot: Any, scene: Any = None, config: Config | None = None):
        if config is not None and not isinstance(config, Config):
            raise TypeError(f"config must be an erg.Config, got {type(config).__name__}")
        self.config = (config if config is not None else Config()).copy()
        self.robot = robot
        self._bare_robot = robot  # without a declared payload (set_payload)
        self.scene = scene
        # The scene as this step sees it: copied from `scene` at the start of every step,
        # read by both the field and the DSM (one consistent scene per step).
        if isinstance(scene, _core.Scene):
            scene.bind(robot)  # an exempt= typo is refused by the add_* that makes it
        self._scene_now = scene.copy() if isinstance(scene, _core.Scene) else scene
        self.dsm = DynamicSafetyMargin(robot, self._scene_now, self.config)  # checks the gains fit
        self.field = NavigationField(robot, self._scene_now, self.config)
        self.detour = Detour(robot, scene, self.config)
        self.nq = robot.nq
        self._kp = np.array(self.config.gains.kp)
        self._kd = np.array(self.config.gains.kd)
        self._kappa_torque = self.config.torque.kappa
        self._deceleration = self.config.governor.deceleration
        self._tau_max = np.array(robot.tau_max)
        self._q_min, self._q_max = np.array(robot.q_min), np.array(robot.q_max)
        self._torque_clipped = np.zeros(self.nq)
        self._q_v = np.zeros(self.nq)
        self._q_v_before: np.ndarray | None = None  # for undo_step
        self._q_r = np.zeros(self.nq)
        self._ready = False
        self._still_since = np.zeros(self.nq)  # q_v where it was last seen moving
        self._still = 0.0  # s since then
        self.last_ik: ik.IKResult | None = None
        # info, or None while it is still to be built from _last (what the last step left).
        self._info: dict[str, Any] | None = {}
        self._last: tuple | None = None

    # -- state ------------------------------------------------------------------------

    @property
    def q_v(self) -> np.ndarray:
        return self._q_v.copy()

    @property
    def q_r(self) -> np.ndarray:
        return self._q_r.copy()

    @property
    def torque_clipped(self) -> np.ndarray:
        return self._torque_clipped.copy()

    @property
    def info(self) -> dict[str, Any]:
        if self._info is None:
            self._info = self._step_info(*self._last)
        return self._info

    @staticmethod
    def _step_info(nf, delta, dsm_info, q_v, q_r, last_ik, dt_used, dt_clamped, elapsed: float,
                   admissible: bool, still: float, step_scale: float) -> dict[str, Any]:
        """The :attr:`info` of a step from what it left: the field value, Δ and the DSM's
        info, the new q_v, the target, the last IK result, the dt used and whether it was
        clamped, the step's wall time, whether the target is admissible, how long q_v
        has been still and the fraction of the step taken."""
        at_target = bool((q_v == q_r).all())  # same shapes: no array_equal checks
        info = {
            "ok": True,
            "dt_used": dt_used,
            "dt_clamped": dt_clamped,
            "delta": delta,
            "step_scale": step_scale,
            "rho": nf.rho,
            "rho_parts": {
                "attraction": nf.attraction,
                "joint_range": nf.joint_range,
                "repulsion": nf.repulsion,
                "circulation": nf.circulation,
            },
            "rho_scale": nf.scale,
            "classes": dsm_info["classes"],
            "limiting_class": dsm_info["limiting_class"],
            "limiting_sample": dsm_info["limiting_sample"],
            "limiting_pair": dsm_info["limiting_pair"],
            "active_pairs": nf.active_pairs,
            "min_distance": nf.min_distance,
            "at_target": at_target,
            "target_admissible": admissible,
            "stalled": admissible and not at_target and still >= STALL_TIME,
            "compute_time": elapsed,
            "dsm_time": dsm_info["compute_time"],
            "dsm_share": dsm_info["compute_time"] / elapsed,
        }
        if last_ik is not None:
            info["ik"] = last_ik
        return info

    def _vector(self, x, name: str) -> np.ndarray:
        return joint_vector(x, self.nq, name)

    def _joint_position(self, q: np.ndarray, i: int) -> str:
        """``q[i]`` described with its joint's name and range, for messages."""
        return (
            f"q[{i}] = {q[i]:g} rad ({self.robot.joint_names[i]}, range "
            f"[{self._q_min[i]:g}, {self._q_max[i]:g}] rad)"
        )

    def _require_reset(self) -> None:
        if not self._ready:
            raise RuntimeError("Governor.reset(q) must be called first")

    def reset(self, q) -> None:
        """Start from rest at ``q``: ``q_v = q_r = q``.

        A ``q`` outside the joint ranges is refused, with no tolerance for encoder
        noise: ``q_v`` there (or anywhere within ``joint_position.delta`` of a limit)
        leaves no admissible prediction, so Δ = 0 and the reference could never move; a
        tolerance would only hide that. Within ``joint_position.delta`` of a limit it is
        accepted with a RuntimeWarning saying so. Nothing is clipped: move the arm
        inside the range first.

        Args:
            q: (nq,) measured configuration, rad.

        Raises:
            ValueError: bad shape, NaN, or ``q`` outside the joint ranges (the joint
                named); the state is unchanged.
        """
        q = self._vector(q, "q")
        outside = np.flatnonzero((q < self._q_min) | (q > self._q_max))
        if outside.size:
            raise ValueError(f"reset: {self._joint_position(q, int(outside[0]))} is outside its range")
        delta = self.config.joint_position.delta
        near = np.flatnonzero((q < self._q_min + delta) | (q > self._q_max - delta))
        if near.size:
            warnings.warn(
                f"reset: {self._joint_position(q, int(near[0]))} is within joint_position.delta = "
                f"{delta:g} rad of a limit: Δ stays 0 (the reference holds) until the arm is "
                "moved away from it",
                RuntimeWarning,
                stacklevel=2,
            )
        self._q_v, self._q_r = q, q.copy()
        self._q_v_before = None
        self._ready = True
        self._info, self._last = {}, None
        self._new_target()
        self.detour.reset()

    def _new_target(self) -> None:
        """Take the field's margins at the new q_r (outside the real-time step) and restart
        the stall clock."""
        self.field.set_target(self._q_r)
        self._still_since, self._still = self._q_v, 0.0

    def undo_step(self) -> None:
        """Take back the last :meth:`step`: ``q_v`` returns to its value before it.
        Real-time (no computation).

        For a step whose command was not sent (a missed deadline): the arm was not
        commanded towards the new ``q_v``, so the loop holds the old one, which an earlier
        step admitted. The target, the field's margins and any detour being followed stay
        as they are (``reset`` and ``set_target`` would drop the path and plan again). A
        second call, or a call before any step since :meth:`reset`, does nothing.
        """
        if self._q_v_before is not None:
            self._q_v, self._q_v_before = self._q_v_before, None

    def set_target(self, q_r) -> None:
        """Set the joint-space target. It need not be admissible: ``q_v`` then settles at
        an admissible configuration near it.

        Args:
            q_r: (nq,) target, rad.
        """
        self._require_reset()
        self._q_r = self._vector(q_r, "q_r")
        self._new_target()
        self.detour.set_target(self._q_v, self._q_r)

    def set_target_pose(self, pose, **ik_options) -> ik.IKResult:
        """Set the target from an end-effector pose by kinematic inversion (docs/method.md §11),
        started from the current ``q_v``. Not a real-time call (a few ms).

        Joint-limit margin: the solution is sought ``navigation.zeta_q`` from the limits
        (a posture clear of them); only if the pose cannot be reached there is it sought
        ``navigation.delta_q`` from them (the static margin). Either is landed on exactly
        when admissible: the field's margins are taken from the target's clearance.

        Args:
            pose: (4, 4) world pose of the end-effector frame (a rigid transform).
            **ik_options: further keyword arguments of :func:`erg.ik.solve_ik`.

        Returns:
            The IK result (also in ``info["ik"]`` and :attr:`last_ik`). An unreachable
            pose sets the closest configuration found as the target and warns.
        """
        self._require_reset()
        pose = ik.validate_pose(pose)
        nav = self.config.navigation
        result = ik.solve_ik(self.robot, pose, self._q_v, margin=nav.zeta_q, **ik_options)
        if not result.reached:
            result = ik.solve_ik(self.robot, pose, self._q_v, margin=nav.delta_q, **ik_options)
        self._q_r = result.q.copy()
        self._new_target()
        self.detour.set_target(self._q_v, self._q_r)
        self.last_ik = result
        self.info["ik"] = result
        if not result.reached:
            warnings.warn(f"set_target_pose: {result.message}", RuntimeWarning, stacklevel=2)
        return result

    def set_payload(self, mass: float, com=(0.0, 0.0, 0.0), inertia=None) -> None:
        """Declare the payload the arm carries, so that the controller's model has it: the
        DSM predicts with it and PD+g compensates its gravity, so the arm reaches q_r
        exactly. Undeclared, a payload leaves a static offset ``K_P⁻¹ J_pᵀ m g`` (up to
        0.01–0.03 rad per joint for 0.5 kg on the Panda with the default gains). Not a real-time call (it
        rebuilds the model and the DSM); ``q_v`` and ``q_r`` are kept.

        Args:
            mass: kg, >= 0 (0: no payload, the model given to the constructor).
            com: (3,) centre of mass in the end-effector frame, m.
            inertia: (3, 3) about the centre of mass in end-effector axes, kg·m²; default
                a point mass.

        Raises:
            ValueError: on bad input (the governor is left as it was).
        """
        if not (isinstance(mass, numbers.Real) and math.isfinite(mass) and mass >= 0.0):
            raise ValueError(f"mass must be a finite number >= 0, got {mass!r}")
        com = np.asarray(com, dtype=np.float64)
        robot = self._bare_robot.with_payload(float(mass), com, inertia) if mass > 0.0 else self._bare_robot
        dsm = DynamicSafetyMargin(robot, self.scene, self.config)
        field = NavigationField(robot, self.scene, self.config)
        self.robot, self.dsm, self.field = robot, dsm, field
        if self._ready:
            self.field.set_target(self._q_r)

    # -- the real-time calls -------------------------------------------------------------

    def step(self, q, dq, dt: float) -> np.ndarray:
        """One ERG update — THE real-time call, once per control tick.

        Copies the scene, then evaluates the navigation field ρ at ``q_v`` and the
        dynamic safety margin Δ from the measured state, both on that copy, in one Rust
        call (the GIL released; it also computes ``g(q)`` for :meth:`torque`), then
        ``q_v ← q_v + dt · Δ · ρ``. The attraction's share of the step is
        capped so that ``q_v`` never passes ``q_r`` and, on the way in, so that it brakes at
        ``config.governor.deceleration``; within one step of an admissible target that no
        held margin repels from (a person the target was set within δ_h of, or every pair
        with ``navigation.target_relative`` off), ``q_v`` lands on it exactly. The whole
        step is shrunk where it would spend more than the DSM's torque margin
        (``info["step_scale"]``).
        A ``dt`` above ``config.governor.dt_max`` (a late tick) is clamped to it: the
        reference was held while the loop was late, and one long step would jump it
        further than the Δ of this tick allows (``info["dt_clamped"]``).
        Nothing else runs but small numpy temporaries; :attr:`info` is built when read.

        Args:
            q: (nq,) measured joint positions, rad.
            dq: (nq,) measured joint velocities, rad/s.
            dt: time since the last step, s, finite and > 0 (the ERG period).

        Returns:
            (nq,) the new applied reference ``q_v`` (a copy).

        Raises:
            ValueError: on bad input (shape, NaN, dt not finite or <= 0); the state and
                :attr:`info` are unchanged.
            RuntimeError: before the first :meth:`reset`.
            Any error of the DSM or the distance evaluation is raised again after
            marking :attr:`info` as failed (``info["ok"]`` False, ``info["error"]``);
            ``q_v`` does not move.
        """
        start = time.perf_counter()
        self._require_reset()
        q = self._vector(q, "q")
        dq = self._vector(dq, "dq")
        if not (isinstance(dt, numbers.Real) and not isinstance(dt, bool) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        dt_max = self.config.governor.dt_max
        dt_clamped = dt > dt_max
        dt_used = dt_max if dt_clamped else float(dt)
        # q_r here is what the field aims at: the target, or a waypoint of a detour.
        q_v, q_r = self._q_v, self.detour.aim(self._q_v, self._q_r, dt_used)

        try:
            if self._scene_now is not self.scene:
                self._scene_now.copy_from(self.scene)
            nf, delta = self.dsm.evaluate_with_field(self.field, q, dq, q_v, q_r)
        except Exception as exc:
            self._info = {"ok": False, "error": f"{type(exc).__name__}: {exc}", "compute_time": time.perf_counter() - start}
            self._last, self._q_v_before = None, None
            raise

        e = q_r - q_v
        distance = math.sqrt(e @ e)
        # On the way into an admissible target (not a waypoint, which is passed through, nor
        # an inadmissible one, which is not landed on: q_v settles where ρ = 0) Δ is capped
        # at √(2·a·|e|∞), a = `deceleration`: q_v comes to rest on q_r instead of stopping
        # dead there, leaving the arm a PD lag behind, at speed, to swing in. The whole step
        # shrinks (ρ's direction kept, so the field's equilibria stay), and any Δ' in [0, Δ]
        # is safe.
        speed = delta
        if self.field.target_admissible and (q_r is self._q_r or np.array_equal(q_r, self._q_r)):
            speed = min(delta, math.sqrt(2.0 * self._deceleration * float(np.abs(e).max(initial=0.0))))
        # σ·Δ·dt: how far the attraction alone would move q_v this tick (ρ_att has norm 1
        # beyond η).
        s = dt_used * speed * nf.scale
        land = s >= distance and self.field.target_admissible and not nf.held.any()
        if land:
            # Land: q_v is within one step of an admissible target and no held margin repels
            # it. Every relative margin's repulsion vanishes at q_r, so q_r is the field's
            # equilibrium: finite-time, exact arrival.
            step = e
        else:
            # The attraction moves q_v by w·e; capped at e, so that q_v never passes q_r.
            w = s / max(distance, self.field.eta)
            step = (dt_used * speed) * nf.rho + (min(w, 1.0) - w) * e
        # The DSM judged the old q_v; the torque is commanded on the new one, K_P·step more
        # (exactly, at the measured state). Shrink the step so that it spends at most the
        # torque margin the DSM found (docs/method.md §3, the discrete step): the command
        # then stays δ_τ inside ±τ_max whatever κ_torque is.
        reach = float(np.abs(self._kp * step).max())
        room = self.dsm.info["classes"]["torque"] / self._kappa_torque
        step_scale = 1.0
        if reach > max(room, 0.0):
            step_scale = max(room, 0.0) / reach
            q_v = q_v + step * step_scale
        else:
            q_v = q_r if land else q_v + step
        self._q_v_before, self._q_v = self._q_v, q_v
        if np.abs(q_v - self._still_since).max() > STALL_MOTION:
            self._still_since, self._still = q_v, 0.0
        else:
            self._still += dt_used

        # The info dict is built from these when read (q_v and q_r are never changed in
        # place, only replaced).
        self._last = (nf, delta, self.dsm.info, q_v, self._q_r, self.last_ik, dt_used, dt_clamped,
                      time.perf_counter() - start, self.field.target_admissible, self._still, step_scale)
        self._info = None
        return q_v.copy()

    def torque(self, q, dq) -> np.ndarray:
        """PD+g on the current ``q_v``: ``K_P (q_v − q) − K_D q̇ + g(q)``, the gains of
        ``config.gains`` (the ones the DSM predicts with), clipped to the robot's
        ``±tau_max``. Real-time: with the ``q`` of the last :meth:`step`, ``g(q)`` is the one
        the step computed (no call into Rust); with another, one ``robot.gravity`` call.

        The DSM keeps the PD+g torque in range while the arm tracks ``q_v`` as predicted;
        the clip is for when it does not (an arm held or pushed far from ``q_v``, a model
        error): what the clip removed is in :attr:`torque_clipped`.

        Args:
            q: (nq,) measured joint positions, rad.
            dq: (nq,) measured joint velocities, rad/s.

        Returns:
            (nq,) commanded torques, N·m, ``|τ_i| ≤ tau_max_i``.

        Raises:
            ValueError: bad input (shape, NaN), or a NaN command (the model's gravity
                overflowed); :attr:`torque_clipped` is unchanged.
        """
        self._require_reset()
        q = self._vector(q, "q")
        dq = self._vector(dq, "dq")
        tau = self._kp * (self._q_v - q) - self._kd * dq + self.dsm.gravity(q)
        if np.isnan(tau).any():  # an infinite one is clipped: its sign is still right
            raise ValueError(f"torque: the command is NaN at q = {q}, dq = {dq}: {tau}")
        sent = np.clip(tau, -self._tau_max, self._tau_max)
        self._torque_clipped = tau - sent
        return sent
