"""The trajectory-based dynamic safety margin (docs/method.md §7), on the Rust core."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from .config import Config
from .navigation import FieldValue, NavigationField


class DynamicSafetyMargin:
    """How far the predicted PD+g transient stays from every constraint.

    With the applied reference ``q_v`` held, the closed loop
    ``M q̈ + C q̇ = K_P (q_v − q) − K_D q̇`` is predicted from the measured state over
    ``config.prediction.horizon`` by symplectic Euler with step
    ``config.prediction.dt``; every sample is checked against torque, joint-range,
    joint-speed, end-effector speed, obstacle, human and self-collision limits, and the
    last one against the terminal energy condition. ``Δ = max(0, min_c κ_c min_k
    margin_c(k))``.

    Args:
        robot: the controller's model (its collision shapes included).
        scene: obstacles (``erg.Scene``); ``None`` for free space (self-collisions are
            still checked). The scene is copied at the start of every evaluation, so
            moving its obstacles (from any thread) needs no call here; a change made
            during an evaluation is seen by the next one.
        config: gains and margins; a copy is kept, so later changes to it have no effect.

    Raises:
        ValueError: the config does not fit the robot (:meth:`erg.Config.check_robot`),
            in particular gains whose prediction diverges at ``prediction.dt`` (the
            message names the gain and its stable bound).

    Attributes:
        info: details of the last evaluation: ``delta``, ``classes`` (Δ_c per class
            name), ``samples`` (the first sample attaining each class's minimum),
            ``limiting_class``, ``limiting_sample``, ``limiting_pair`` (a dict naming
            the robot shape and obstacle or other shape, for distance classes),
            ``energy_max``, ``energy_terminal``, ``compute_time`` (s).
    """

    def __init__(self, robot: _core.Robot, scene: Any = None, config: Config | None = None):
        for value, name, kind in ((robot, "robot", _core.Robot), (scene, "scene", _core.Scene), (config, "config", Config)):
            if not (isinstance(value, kind) or (value is None and name != "robot")):
                raise TypeError(f"{name} must be an erg.{kind.__name__}, got {type(value).__name__}")
        self.config = (config if config is not None else Config()).copy()
        self.config.check_robot(robot)
        self.robot = robot
        self.scene = scene
        self._core = _core.Dsm(robot, scene, self.config.to_dict())
        self.info: dict[str, Any] = {}
        # g at the q of the last evaluate_with_field (read-only), for gravity().
        self._gravity_q: np.ndarray | None = None
        self._gravity: np.ndarray | None = None

    def evaluate(self, q, dq, q_v) -> float:
        """Δ (rad/s per unit of navigation field) from the measured ``q``, ``dq`` (nq,)
        with ``q_v`` (nq,) held; details in :attr:`info`. Releases the GIL."""
        self.info = self._core.evaluate(q, dq, q_v, False)
        return self.info["delta"]

    def evaluate_with_field(self, field: NavigationField, q, dq, q_v, q_r) -> tuple[FieldValue, float]:
        """``field.evaluate(q_v, q_r)`` and :meth:`evaluate` ``(q, dq, q_v)`` in one call into
        the core, the GIL released once; the same values as the two calls. The distances
        at ``q_v`` are computed once, for the field and for the automatic energy
        threshold, and ``g(q)`` is computed for :meth:`gravity`.

        Args:
            field: the navigation field of this DSM's robot, on this DSM's scene.
            q, dq: (nq,) measured state (float64).
            q_v: (nq,) applied reference; q_r: (nq,) target (float64, finite).

        Returns:
            (the field's value, Δ); details in :attr:`info` (``compute_time``: the DSM's
            part).

        Raises:
            ValueError: a field on another scene or robot, or bad input.
        """
        if field.scene is not self.scene:
            raise ValueError("the navigation field must read the DSM's scene")
        q = np.array(q, dtype=np.float64)  # the copy gravity() compares with
        value, self.info, gravity = field.with_margins(
            lambda: self._core.evaluate_with_field(field._core, q, dq, q_v, q_r), q_r)
        gravity.flags.writeable = False
        self._gravity_q, self._gravity = q, gravity
        return FieldValue(*value), self.info["delta"]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``g(q)`` (nq,), N·m: the one :meth:`evaluate_with_field` computed when ``q`` is the
        one it was given (no call into the core; read-only), else ``robot.gravity(q)``.

        Args:
            q: (nq,) float64 array, rad.
        """
        if self._gravity_q is not None and q.shape == self._gravity_q.shape and (q == self._gravity_q).all():
            return self._gravity
        return self.robot.gravity(q)

    def predict(self, q, dq, q_v) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The prediction itself: ``t`` (N+1,), ``q``, ``dq``, ``tau`` (N+1, nq); also
        evaluates, so :attr:`info` describes this prediction."""
        self.info = self._core.evaluate(q, dq, q_v, True)
        return self._core.trajectory()
