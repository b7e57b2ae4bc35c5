"""The trajectory-based dynamic safety margin (docs/method.md §7), on the Rust core."""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from .config import Config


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

    def evaluate(self, q, dq, q_v) -> float:
        """Δ (rad/s per unit of navigation field) from the measured ``q``, ``dq`` (nq,)
        with ``q_v`` (nq,) held; details in :attr:`info`. Releases the GIL."""
        self.info = self._core.evaluate(q, dq, q_v, False)
        return self.info["delta"]

    def predict(self, q, dq, q_v) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The prediction itself: ``t`` (N+1,), ``q``, ``dq``, ``tau`` (N+1, nq); also
        evaluates, so :attr:`info` describes this prediction."""
        self.info = self._core.evaluate(q, dq, q_v, True)
        return self._core.trajectory()
