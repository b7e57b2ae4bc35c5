"""The Explicit Reference Governor: navigation field × dynamic safety margin (DESIGN.md §2).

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

__all__ = ["Governor"]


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
        info: details of the last :meth:`step`: ``delta`` (Δ, rad/s), ``rho`` (nq,),
            ``rho_parts`` (attraction, joint_range, repulsion, circulation: (nq,) each),
            ``classes`` (Δ_c per class), ``limiting_class``, ``limiting_sample``,
            ``limiting_pair``, ``active_pairs``, ``min_distance`` (m, at q_v),
            ``at_target``, ``compute_time`` (s, the whole step), ``dsm_time`` (s) and
            ``dsm_share`` (its fraction of the step); and after :meth:`set_target_pose`,
            ``ik`` (the :class:`erg.ik.IKResult`). Built when first read after a step
            (the real-time path only keeps what it is made of).
        last_ik: the last :class:`erg.ik.IKResult`, or None.
    """

    def __init__(self, robot: Any, scene: Any = None, config: Config | None = None):
        if config is not None and not isinstance(config, Config):
            raise TypeError(f"config must be an erg.Config, got {type(config).__name__}")
        self.config = (config if config is not None else Config()).copy()
        self.robot = robot
        self.scene = scene
        # The scene as this step sees it: copied from `scene` at the start of every step,
        # read by both the field and the DSM (one consistent scene per step).
        self._scene_now = scene.copy() if isinstance(scene, _core.Scene) else scene
        self.dsm = DynamicSafetyMargin(robot, self._scene_now, self.config)  # checks the gains fit
        self.field = NavigationField(robot, self._scene_now, self.config)
        self.nq = robot.nq
        self._kp = np.array(self.config.gains.kp)
        self._kd = np.array(self.config.gains.kd)
        self._q_v = np.zeros(self.nq)
        self._q_r = np.zeros(self.nq)
        self._ready = False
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
    def info(self) -> dict[str, Any]:
        if self._info is None:
            self._info = self._step_info(*self._last)
        return self._info

    @staticmethod
    def _step_info(nf, delta, dsm_info, q_v, q_r, last_ik, elapsed: float) -> dict[str, Any]:
        """The :attr:`info` of a step from what it left: the field value, Δ and the DSM's
        info, the new q_v, the target, the last IK result and the step's wall time."""
        info = {
            "delta": delta,
            "rho": nf.rho,
            "rho_parts": {
                "attraction": nf.attraction,
                "joint_range": nf.joint_range,
                "repulsion": nf.repulsion,
                "circulation": nf.circulation,
            },
            "classes": dsm_info["classes"],
            "limiting_class": dsm_info["limiting_class"],
            "limiting_sample": dsm_info["limiting_sample"],
            "limiting_pair": dsm_info["limiting_pair"],
            "active_pairs": nf.active_pairs,
            "min_distance": nf.min_distance,
            "at_target": bool((q_v == q_r).all()),  # same shapes: no array_equal checks
            "compute_time": elapsed,
            "dsm_time": dsm_info["compute_time"],
            "dsm_share": dsm_info["compute_time"] / elapsed,
        }
        if last_ik is not None:
            info["ik"] = last_ik
        return info

    def _vector(self, x, name: str) -> np.ndarray:
        return joint_vector(x, self.nq, name)

    def _require_reset(self) -> None:
        if not self._ready:
            raise RuntimeError("Governor.reset(q) must be called first")

    def reset(self, q) -> None:
        """Start from rest at ``q``: ``q_v = q_r = q``.

        Args:
            q: (nq,) measured configuration, rad.
        """
        q = self._vector(q, "q")
        self._q_v, self._q_r = q, q.copy()
        self._ready = True
        self._info, self._last = {}, None

    def set_target(self, q_r) -> None:
        """Set the joint-space target. It need not be admissible: ``q_v`` then settles at
        an admissible configuration near it.

        Args:
            q_r: (nq,) target, rad.
        """
        self._require_reset()
        self._q_r = self._vector(q_r, "q_r")

    def set_target_pose(self, pose, **ik_options) -> ik.IKResult:
        """Set the target from an end-effector pose by kinematic inversion (DESIGN.md §5),
        started from the current ``q_v``. Not a real-time call (a few ms).

        Joint-limit margin: the solution is sought ``navigation.zeta_q`` from the limits,
        outside the joint-range repulsion, so that ``q_v`` can land on it exactly; only if
        the pose cannot be reached there is it sought ``navigation.delta_q`` from them (the
        static margin), and ``q_v`` then settles at an approximation within ``zeta_q``.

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
        self.last_ik = result
        self.info["ik"] = result
        if not result.reached:
            warnings.warn(f"set_target_pose: {result.message}", RuntimeWarning, stacklevel=2)
        return result

    # -- the real-time calls -------------------------------------------------------------

    def step(self, q, dq, dt: float) -> np.ndarray:
        """One ERG update — THE real-time call, once per control tick.

        Copies the scene, then evaluates the navigation field ρ at ``q_v`` (one Rust
        call: ``robot.near_pairs``) and the dynamic safety margin Δ from the measured
        state (one Rust call, the GIL released), both on that copy, then
        ``q_v ← q_v + dt · Δ · ρ``. The attraction's share of the step is
        capped so that ``q_v`` never passes ``q_r``: where it would, it lands on it.
        Nothing else runs but small numpy temporaries; :attr:`info` is built when read.

        Args:
            q: (nq,) measured joint positions, rad.
            dq: (nq,) measured joint velocities, rad/s.
            dt: time since the last step, s, > 0 (the ERG period).

        Returns:
            (nq,) the new applied reference ``q_v`` (a copy).

        Raises:
            ValueError: on bad input (shape, NaN, dt <= 0); the state is unchanged. An
                error raised by the DSM or the distance evaluation leaves ``q_v`` unchanged
                too.
            RuntimeError: before the first :meth:`reset`.
        """
        start = time.perf_counter()
        self._require_reset()
        q = self._vector(q, "q")
        dq = self._vector(dq, "dq")
        if not (isinstance(dt, numbers.Real) and not isinstance(dt, bool) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        q_v, q_r = self._q_v, self._q_r

        if self._scene_now is not self.scene:
            self._scene_now.copy_from(self.scene)
        nf = self.field.evaluate(q_v, q_r)
        delta = self.dsm.evaluate(q, dq, q_v)

        s = dt * delta
        e = q_r - q_v
        # ρ_att = e / max(‖e‖, η): the attraction moves q_v by s / max(‖e‖, η) of the way
        # to q_r; at most all of it, and then q_v lands on q_r (moved by the other parts).
        if s < max(math.sqrt(e @ e), self.field.eta):
            q_v = q_v + s * nf.rho
        else:
            q_v = q_r + s * (nf.rho - nf.attraction)
        self._q_v = q_v

        # The info dict is built from these when read (q_v and q_r are never changed in
        # place, only replaced).
        self._last = (nf, delta, self.dsm.info, q_v, q_r, self.last_ik, time.perf_counter() - start)
        self._info = None
        return q_v.copy()

    def torque(self, q, dq) -> np.ndarray:
        """PD+g on the current ``q_v``: ``K_P (q_v − q) − K_D q̇ + g(q)``, the gains of
        ``config.gains`` (the ones the DSM predicts with). Real-time: one more Rust call
        (``robot.gravity``), a third crossing per tick on top of :meth:`step`'s two.

        Args:
            q: (nq,) measured joint positions, rad.
            dq: (nq,) measured joint velocities, rad/s.

        Returns:
            (nq,) commanded torques, N·m (not clipped: the DSM keeps them in range).
        """
        self._require_reset()
        q = self._vector(q, "q")
        dq = self._vector(dq, "dq")
        return self._kp * (self._q_v - q) - self._kd * dq + self.robot.gravity(q)
