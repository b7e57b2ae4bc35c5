"""The simulated arm: a plant that is not the controller's own model.

The controller (``erg.Robot``, Rust) and the plant (Pinocchio, C++) are built
independently from the URDF, and the plant can be made deliberately wrong
with respect to the controller: an extra payload, scaled link masses, joint
friction, measurement noise and a measurement delay.

Integration: semi-implicit (symplectic) Euler over ``substeps`` sub-steps of
``h = dt / substeps``: ``q̈ = ABA(q, q̇, τ + τ_f)``, ``q̇ += h q̈``, ``q += h q̇``.
Symplectic Euler keeps the energy of the frictionless arm bounded (no drift),
and it is the same scheme as the DSM's prediction (docs/method.md §7.1).

Friction ``τ_f = −viscous·q̇ − coulomb·tanh(q̇ / 0.01)``: the sign function is
smoothed over ±0.01 rad/s so it has a derivative. That derivative is steep (a
wrist with 1 N·m of Coulomb friction and 0.01 kg·m² of inertia damps at
10⁴ s⁻¹), so explicit friction would be unstable at 1 kHz. Friction is
therefore integrated linearly implicitly: with ``D = −∂τ_f/∂q̇`` (diagonal,
>= 0), ``(M + h D) q̈ = τ + τ_f(q̇) − C q̇ − g``, which is ABA with ``h D``
added to the joints' armature. Stable for any friction; without friction it
is the plain ABA step. The URDF's own joint ``damping``/``friction`` values
are not used: friction is what the arguments say.

There are no joint stops: the plant moves wherever the torques take it.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
import pinocchio as pin

from ._checks import joint_vector
from .robots import example_robot_data_dir

__all__ = ["ENGINES", "Plant", "SimulatedArm", "panda"]

# Velocity scale of the smoothed Coulomb sign, rad/s.
COULOMB_SMOOTHING = 0.01

_PANDA_URDF = Path("robots/panda_description/urdf/panda_collision.urdf")
_PANDA_LOCKED = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


def _per_joint(value, n: int, name: str) -> np.ndarray:
    """A scalar or (n,) array as a non-negative finite (n,) float64 array."""
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)).copy()
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number or an array of {n} numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ValueError(f"{name} must be finite and >= 0, got {arr.tolist()}")
    return arr


def _check_options(mass_scale, substeps, dt, delay_ticks) -> None:
    """The options every engine shares, checked before a model is built."""
    if not (np.isfinite(mass_scale) and mass_scale > 0.0):
        raise ValueError(f"mass_scale must be > 0, got {mass_scale}")
    if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be > 0, got {dt}")
    if not (isinstance(delay_ticks, (int, np.integer)) and delay_ticks >= 0):
        raise ValueError(f"delay_ticks must be an integer >= 0, got {delay_ticks!r}")


def _payload(mass, com, inertia) -> tuple[np.ndarray, np.ndarray]:
    """The payload's (3,) centre of mass and (3, 3) inertia, checked; ``inertia`` None is 0."""
    if not (np.isfinite(mass) and mass >= 0.0):
        raise ValueError(f"payload_mass must be >= 0, got {mass}")
    com = np.array(com, dtype=np.float64)
    if com.shape != (3,) or not np.all(np.isfinite(com)):
        raise ValueError(f"payload_com must be 3 finite numbers, got {com.tolist()}")
    inertia = np.zeros((3, 3)) if inertia is None else np.array(inertia, dtype=np.float64)
    if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)) or not np.allclose(inertia, inertia.T):
        raise ValueError("payload_inertia must be a finite symmetric (3, 3) array")
    return com, inertia


class SimulatedArm:
    """What every simulated arm shares, whatever computes its dynamics: the torque
    clip, the clock and the measurement (noise drawn once per tick, the delay line).

    An engine builds its model, calls :meth:`_setup`, and implements
    :meth:`_advance` (and extends :meth:`reset` if it keeps its own state).
    """

    def _setup(self, joint_names, tau_max, *, dt, substeps, seed, viscous, coulomb, noise_q, noise_dq,
               delay_ticks) -> None:
        n = len(joint_names)
        self.nq = n
        self.joint_names = list(joint_names)
        self.tau_max = np.array(tau_max, dtype=np.float64)
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.viscous = _per_joint(viscous, n, "viscous")
        self.coulomb = _per_joint(coulomb, n, "coulomb")
        self.noise_q = _per_joint(noise_q, n, "noise_q")
        self.noise_dq = _per_joint(noise_dq, n, "noise_dq")
        self.delay_ticks = int(delay_ticks)
        self._has_friction = bool(np.any(self.viscous > 0.0) or np.any(self.coulomb > 0.0))
        self._has_noise = bool(np.any(self.noise_q > 0.0) or np.any(self.noise_dq > 0.0))
        self._rng = np.random.default_rng(seed)
        self._fifo: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=self.delay_ticks + 1)

    def _advance(self, tau: np.ndarray) -> None:
        """Integrate one tick under the clipped torque ``tau``: ``self._q``, ``self._dq`` := the new state."""
        raise NotImplementedError

    def reset(self, q, dq=None) -> None:
        """Set the state, zero the clock, and fill the measurement delay line
        with this state.

        Args:
            q: (nq,) joint positions, rad.
            dq: (nq,) joint velocities, rad/s; default zero.
        """
        q = joint_vector(q, self.nq, "q")
        dq = np.zeros(self.nq) if dq is None else joint_vector(dq, self.nq, "dq")
        self._q, self._dq = q, dq
        self.t = 0.0
        self.last_tau_applied = np.zeros(self.nq)
        self._fifo.clear()
        sample = self._sample()
        for _ in range(self.delay_ticks + 1):
            self._fifo.append(sample)

    def step(self, tau) -> None:
        """Advance one tick (``dt``) under the torque ``tau``, held constant.

        Args:
            tau: (nq,) commanded joint torques, N·m; clipped to ±``tau_max``,
                the clipped value recorded in ``last_tau_applied``.
        """
        tau = np.clip(joint_vector(tau, self.nq, "tau"), -self.tau_max, self.tau_max)
        self.last_tau_applied = tau
        self._advance(tau)
        self.t += self.dt
        self._fifo.append(self._sample())

    def _sample(self) -> tuple[np.ndarray, np.ndarray]:
        """The measurement of the current state. Noise is drawn once per tick,
        so repeated ``measure()`` calls within a tick agree."""
        if not self._has_noise:
            return self._q.copy(), self._dq.copy()
        return (
            self._q + self.noise_q * self._rng.standard_normal(self.nq),
            self._dq + self.noise_dq * self._rng.standard_normal(self.nq),
        )

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """What the controller sees: the state ``delay_ticks`` ticks ago, with noise.

        Returns:
            (q, dq): (nq,) rad and (nq,) rad/s, fresh copies.
        """
        q, dq = self._fifo[0]
        return q.copy(), dq.copy()

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The true current state (q (nq,) rad, dq (nq,) rad/s), copies."""
        return self._q.copy(), self._dq.copy()


class Plant(SimulatedArm):
    """Pinocchio forward dynamics of an arm, with model mismatch, friction,
    torque saturation, measurement noise and delay.

    Coordinates: ``q`` (nq,) in rad (m for prismatic joints), in the order of
    ``joint_names`` (the URDF's depth-first order, the same as ``erg.Robot``'s).
    Only 1-DoF joints are supported (nq == nv).

    Args:
        urdf: path of the URDF.
        locked_joints: {joint name: position} of joints removed from the model
            and fixed at that position (e.g. gripper fingers).
        payload_frame: frame carrying the payload (required if
            ``payload_mass`` > 0).
        payload_mass: payload mass, kg, >= 0.
        payload_com: (3,) payload centre of mass in ``payload_frame``, m.
        payload_inertia: (3, 3) payload rotational inertia about its centre
            of mass in ``payload_frame`` axes, kg·m²; default 0 (point mass).
        mass_scale: factor on every link's mass and rotational inertia (the
            centres of mass stay), > 0; applied before the payload is added.
        viscous: viscous friction, N·m·s/rad, scalar or (nq,), >= 0.
        coulomb: Coulomb friction, N·m, scalar or (nq,), >= 0.
        substeps: integration sub-steps per ``step``, >= 1.
        dt: duration of one ``step`` (one control tick), s.
        seed: seed of the measurement-noise generator.
        noise_q: std dev of the position noise, rad, scalar or (nq,).
        noise_dq: std dev of the velocity noise, rad/s, scalar or (nq,).
        delay_ticks: ``measure()`` returns the state this many ticks old.
        armature: rotor inertia reflected to each joint, kg·m², scalar or
            (nq,), >= 0, added to the URDF's (the controller's model has none).

    Raises:
        ValueError: on any invalid argument, unknown joint or frame, or a
            model with multi-DoF joints.
    """

    def __init__(
        self,
        urdf,
        locked_joints: dict[str, float] | None = None,
        *,
        payload_frame: str | None = None,
        payload_mass: float = 0.0,
        payload_com=(0.0, 0.0, 0.0),
        payload_inertia=None,
        mass_scale: float = 1.0,
        viscous=0.0,
        coulomb=0.0,
        substeps: int = 1,
        dt: float = 1e-3,
        seed: int | None = None,
        noise_q=0.0,
        noise_dq=0.0,
        delay_ticks: int = 0,
        armature=0.0,
    ):
        _check_options(mass_scale, substeps, dt, delay_ticks)
        self.model = self._build_model(urdf, locked_joints or {})
        if self.model.nq != self.model.nv:
            raise ValueError("Plant supports only 1-DoF joints (the model has nq != nv)")
        if mass_scale != 1.0:
            for i in range(1, self.model.njoints):
                I = self.model.inertias[i]
                self.model.inertias[i] = pin.Inertia(I.mass * mass_scale, I.lever, I.inertia * mass_scale)
        if payload_mass != 0.0:
            self._add_payload(payload_frame, payload_mass, payload_com, payload_inertia)
        self.data = self.model.createData()
        self._setup([self.model.names[i] for i in range(1, self.model.njoints)], self.model.effortLimit,
                    dt=dt, substeps=substeps, seed=seed, viscous=viscous, coulomb=coulomb, noise_q=noise_q,
                    noise_dq=noise_dq, delay_ticks=delay_ticks)
        self.model.armature = np.array(self.model.armature) + _per_joint(armature, self.nq, "armature")
        self._armature = np.array(self.model.armature, dtype=np.float64)
        self.reset(pin.neutral(self.model))

    @classmethod
    def panda(cls, **kwargs) -> "Plant":
        """The Franka Emika Panda (fingers locked at 0, payload on "panda_hand_tcp").

        Args:
            **kwargs: any keyword argument of :class:`Plant`.
        """
        kwargs.setdefault("payload_frame", "panda_hand_tcp")
        return cls(example_robot_data_dir() / _PANDA_URDF, _PANDA_LOCKED, **kwargs)

    @staticmethod
    def _build_model(urdf, locked: dict[str, float]) -> pin.Model:
        path = Path(urdf)
        if not path.is_file():
            raise ValueError(f"URDF file not found: {path}")
        try:
            full = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            raise ValueError(f"cannot build a model from {path}: {exc}") from None
        if not locked:
            return full
        unknown = [name for name in locked if not full.existJointName(name)]
        if unknown:
            raise ValueError(f"unknown locked joints: {unknown}")
        q_ref = pin.neutral(full)
        for name, value in locked.items():
            q_ref[full.joints[full.getJointId(name)].idx_q] = value
        return pin.buildReducedModel(full, [full.getJointId(name) for name in locked], q_ref)

    def _add_payload(self, frame_name, mass, com, inertia) -> None:
        if frame_name is None or not self.model.existFrame(frame_name):
            raise ValueError(f"payload_frame must name a frame of the model, got {frame_name!r}")
        com, inertia = _payload(mass, com, inertia)
        frame = self.model.frames[self.model.getFrameId(frame_name)]
        self.model.inertias[frame.parentJoint] += frame.placement.act(pin.Inertia(mass, com, inertia))

    def _advance(self, tau: np.ndarray) -> None:
        model, data, q, dq = self.model, self.data, self._q, self._dq
        h = self.dt / self.substeps
        for _ in range(self.substeps):
            if self._has_friction:
                tanh = np.tanh(dq / COULOMB_SMOOTHING)
                tau_f = -self.viscous * dq - self.coulomb * tanh
                model.armature = self._armature + h * (
                    self.viscous + self.coulomb / COULOMB_SMOOTHING * (1.0 - tanh * tanh)
                )
                ddq = pin.aba(model, data, q, dq, tau + tau_f)
            else:
                ddq = pin.aba(model, data, q, dq, tau)
            dq = dq + h * ddq
            q = q + h * dq
        if self._has_friction:
            model.armature = self._armature  # the model's own: the URDF's plus the rotors'
        self._q, self._dq = q, dq

    def energy(self) -> float:
        """Total mechanical energy of the true state (kinetic + gravity potential), J."""
        kinetic = pin.computeKineticEnergy(self.model, self.data, self._q, self._dq)
        return kinetic + pin.computePotentialEnergy(self.model, self.data, self._q)


#: The engines that can compute a simulated arm's dynamics.
ENGINES = ("pinocchio", "mujoco")


def panda(engine: str = "pinocchio", **kwargs) -> SimulatedArm:
    """The simulated Panda of ``engine``: :meth:`Plant.panda` (Pinocchio, the default)
    or ``erg.mujoco_plant.MujocoPlant.panda`` (MuJoCo, an independent physics engine;
    needs the ``mujoco`` package, ``pip install erg[mujoco]``).

    Args:
        engine: one of :data:`ENGINES`.
        **kwargs: the plant's keyword arguments (the same for both engines).

    Raises:
        ValueError: on an unknown engine or a bad argument.
        ImportError: ``engine="mujoco"`` without the ``mujoco`` package.
    """
    if engine == "pinocchio":
        return Plant.panda(**kwargs)
    if engine == "mujoco":
        try:
            from .mujoco_plant import MujocoPlant  # optional dependency
        except ImportError as exc:
            raise ImportError(f"engine 'mujoco' needs the mujoco package (pip install erg[mujoco]): {exc}") from None
        return MujocoPlant.panda(**kwargs)
    raise ValueError(f"engine must be one of {', '.join(map(repr, ENGINES))}, got {engine!r}")
