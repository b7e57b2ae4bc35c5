"""Configuration of the Explicit Reference Governor (``erg.Config``).

A :class:`Config` holds every tuning value of the governor: the PD+g gains, the
prediction used by the dynamic safety margin (DSM), the gain ``kappa`` and the
absolute safety margin ``delta`` of every constraint class, and the navigation
field (NF) parameters.  ``Config()`` gives defaults for the Franka Emika Panda.

It maps one to one onto a TOML file in which every table and every key is
optional (missing ones keep their default)::

    [gains]           # kp (N·m/rad), kd (N·m·s/rad): per-joint arrays
    [prediction]      # horizon (s), dt (s), mode = "exact" | "fast", distance_stride
    [terminal]        # kappa, energy_max (J, or "auto" for the Lyapunov threshold)
    [torque]          # kappa, delta (N·m)
    [joint_position]  # kappa, delta (rad)
    [joint_speed]     # kappa, delta (rad/s)
    [ee_speed]        # kappa, v_max (m/s), omega_max (rad/s), delta_linear, delta_angular
    [obstacles]       # kappa, delta (m), zeta (m)
    [self_collision]  # kappa, delta (m), zeta (m)
    [humans]          # kappa, delta (m), zeta (m), approach_speed (m/s)
    [navigation]      # eta (rad), zeta_q (rad), delta_q (rad), circulation

Attribute names follow the tables: ``config.gains.kp``,
``config.prediction.horizon``, ``config.torque.kappa``.

Units of the gains ``kappa``.  The governor moves the applied reference as
``q̇_v = Δ·ρ`` with ``ρ`` the navigation field (a direction of norm about 1)
and ``Δ = min_c κ_c · margin_c``, so ``Δ`` is a joint speed in rad/s and
``κ_c`` has units of (rad/s) per unit of the constraint's margin: 1/s for
joint positions, rad/(N·m·s) for torques, rad/m for speeds in m/s, rad/(m·s)
for distances, rad/(J·s) for the terminal energy.  The defaults are chosen so
that ``κ_c · margin`` is about 1 rad/s when the margin is a comfortable
fraction of the constraint's range: far from every boundary the reference
moves at about 1 rad/s, and it slows down linearly as a margin shrinks.

Validation.  Every value is checked when a table is built, loaded, updated or
assigned (``config.torque.kappa = 0.5`` is checked too).  Bad input — a wrong
type, NaN or infinity, a value out of range, an unknown table or key — raises
``ValueError`` with a message that names the table and the key, e.g.
``"[torque] kappa must be > 0, got -1"``.  The gain arrays are stored as
read-only float64 arrays, so they cannot be changed behind the validation's
back; assign a new array, or use :meth:`Config.updated`.

Gains are per joint and the defaults are for the 7-joint Panda: a robot with a
different number of joints needs its gains given explicitly;
:meth:`Config.check_robot` tells you when they do not match.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Union

import numpy as np

try:  # Python >= 3.11
    import tomllib as _toml_reader
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 fallback
    import tomli as _toml_reader  # type: ignore[no-redef]

import tomli_w

__all__ = [
    "Config",
    "GainsConfig",
    "PredictionConfig",
    "TerminalConfig",
    "TorqueConfig",
    "JointPositionConfig",
    "JointSpeedConfig",
    "EESpeedConfig",
    "ObstaclesConfig",
    "SelfCollisionConfig",
    "HumansConfig",
    "NavigationConfig",
]

PREDICTION_MODES = ("exact", "fast")


# --------------------------------------------------------------------------
# Value checks.  Each takes (table, key, value) and returns the normalized
# value or raises ValueError naming "[table] key".
# --------------------------------------------------------------------------


def _show(value: Any) -> str:
    """How a bad value is shown in an error message."""
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, np.ndarray):
        return np.array2string(value, separator=", ", threshold=20)
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _real(table: str, key: str, value: Any) -> float:
    if not _is_real(value):
        raise ValueError(
            f"[{table}] {key} must be a number, got {_show(value)} "
            f"({type(value).__name__})"
        )
    try:
        x = float(value)
    except OverflowError:  # an int beyond the float range
        x = math.inf
    if not math.isfinite(x):
        raise ValueError(f"[{table}] {key} must be finite, got {_show(value)}")
    return x


def _positive(table: str, key: str, value: Any) -> float:
    x = _real(table, key, value)
    if not x > 0.0:
        raise ValueError(f"[{table}] {key} must be > 0, got {_show(value)}")
    return x


def _nonnegative(table: str, key: str, value: Any) -> float:
    x = _real(table, key, value)
    if not x >= 0.0:
        raise ValueError(f"[{table}] {key} must be >= 0, got {_show(value)}")
    return x


def _positive_int(table: str, key: str, value: Any) -> int:
    if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
        raise ValueError(
            f"[{table}] {key} must be an integer, got {_show(value)} "
            f"({type(value).__name__})"
        )
    n = int(value)
    if n < 1:
        raise ValueError(f"[{table}] {key} must be >= 1, got {_show(value)}")
    return n


def _mode(table: str, key: str, value: Any) -> str:
    if not isinstance(value, str) or value not in PREDICTION_MODES:
        choices = " or ".join(repr(m) for m in PREDICTION_MODES)
        raise ValueError(f"[{table}] {key} must be {choices}, got {_show(value)}")
    return value


def _energy(table: str, key: str, value: Any) -> Union[float, str]:
    if isinstance(value, str):
        if value == "auto":
            return value
        raise ValueError(
            f"[{table}] {key} must be a number > 0 or \"auto\", got {_show(value)}"
        )
    if not _is_real(value):
        raise ValueError(
            f"[{table}] {key} must be a number > 0 or \"auto\", got {_show(value)} "
            f"({type(value).__name__})"
        )
    return _positive(table, key, value)


def _gain_array(table: str, key: str, value: Any) -> np.ndarray:
    if isinstance(value, (str, bytes, Mapping)) or _is_real(value) or value is None:
        raise ValueError(
            f"[{table}] {key} must be a 1-D array of per-joint gains, got {_show(value)}"
        )
    try:
        raw = np.asarray(value)
    except (ValueError, TypeError) as exc:  # ragged nesting and the like
        raise ValueError(
            f"[{table}] {key} must be a 1-D array of per-joint gains, got {_show(value)}"
        ) from exc
    if raw.ndim != 1:
        raise ValueError(
            f"[{table}] {key} must be a 1-D array of per-joint gains, "
            f"got an array of shape {raw.shape}"
        )
    if raw.size == 0:
        raise ValueError(f"[{table}] {key} must not be empty")
    if raw.dtype.kind not in "iuf":
        raise ValueError(
            f"[{table}] {key} must contain numbers, got {_show(value)}"
        )
    arr = np.array(raw, dtype=np.float64)  # always a fresh copy
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"[{table}] {key} must be finite, got {_show(arr)}")
    if not np.all(arr > 0.0):
        bad = int(np.flatnonzero(~(arr > 0.0))[0])
        raise ValueError(
            f"[{table}] {key} must be > 0 on every joint, got {arr[bad]:g} on joint "
            f"{bad + 1} (of {arr.size})"
        )
    arr.flags.writeable = False
    return arr


def _unknown_keys_message(kind: str, names: list[str], known: list[str], where: str) -> str:
    quoted = ", ".join(f"'{n}'" for n in names)
    plural = "s" if len(names) > 1 else ""
    hints = []
    for n in names:
        close = difflib.get_close_matches(str(n), known, n=1)
        if close:
            hints.append((n, close[0]))
    msg = f"unknown {kind}{plural} {quoted}{where}"
    if len(names) == 1 and hints:
        msg += f" (did you mean '{hints[0][1]}'?)"
    elif hints:
        msg += " (did you mean " + ", ".join(f"'{b}' for '{a}'" for a, b in hints) + "?)"
    return msg + f"; known: {', '.join(known)}"


# --------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------


class _Table:
    """Base of the table dataclasses: per-key validation on every assignment,
    cross-key checks once the table is complete, TOML-friendly dict export."""

    _table: ClassVar[str] = ""
    _checks: ClassVar[dict[str, Any]] = {}

    def __setattr__(self, name: str, value: Any) -> None:
        check = type(self)._checks.get(name)
        if check is None:
            raise AttributeError(
                _unknown_keys_message("key", [name], list(type(self)._checks), f" in [{self._table}]")
            )
        value = check(self._table, name, value)
        if not self.__dict__.get("_ready", False):
            object.__setattr__(self, name, value)
            return
        old = self.__dict__[name]
        object.__setattr__(self, name, value)
        try:
            self._check()
        except ValueError:
            object.__setattr__(self, name, old)
            raise

    def __post_init__(self) -> None:
        self._check()
        object.__setattr__(self, "_ready", True)

    def _check(self) -> None:
        """Checks involving several keys of the table (overridden)."""

    @classmethod
    def keys(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None = None, base: "_Table | None" = None):
        """Build the table from a mapping of keys; missing keys come from
        ``base`` (default: the table's defaults)."""
        if d is None:
            d = {}
        if not isinstance(d, Mapping):
            raise ValueError(
                f"[{cls._table}] must be a table (a mapping of keys), got {_show(d)} "
                f"({type(d).__name__})"
            )
        known = cls.keys()
        unknown = [k for k in d if k not in known]
        if unknown:
            raise ValueError(
                _unknown_keys_message("key", [str(k) for k in unknown], known, f" in [{cls._table}]")
            )
        values = base.to_dict() if base is not None else {}
        values.update(d)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key in self.keys():
            value = getattr(self, key)
            if isinstance(value, np.ndarray):
                value = [float(x) for x in value]
            out[key] = value
        return out

    def copy(self):
        return type(self).from_dict(self.to_dict())

    def _zeta_above_delta(self, zeta: str = "zeta", delta: str = "delta") -> None:
        z, dl = getattr(self, zeta), getattr(self, delta)
        if not z > dl:
            raise ValueError(
                f"[{self._table}] {zeta} must be > {delta} (the influence margin must "
                f"exceed the safety margin), got {zeta} = {z:g}, {delta} = {dl:g}"
            )


# Defaults of the gains: the usual joint-impedance stiffness for the Panda
# (Franka example controllers / literature): stiff proximal joints, soft wrist.
_PANDA_KP = (120.0, 120.0, 120.0, 100.0, 50.0, 45.0, 15.0)  # N·m/rad
# Damping about critical, kd_i ≈ 2 √(kp_i M_ii) with M_ii the ready pose's joint
# inertias (0.53, 1.55, 0.98, 0.96, 0.043, 0.054, 0.0067 kg·m²); joint 7 is
# already over-damped at 1 and cannot take more. Why not lighter: the DSM predicts
# with the controller's model, so an unmodelled payload leaves a static error
# whose predicted transient must have died out by the end of the horizon for the
# terminal condition (E_N ≤ E_max ≈ 0.1 J) to let the reference move; with the
# literature's ζ ≈ 0.3 a 1 kg payload keeps E_N above E_max at rest and the arm
# stalls. Why not heavier: symplectic Euler at 1 ms needs dt·λ(M⁻¹K_D) < 2 on
# every mode; these give at most 1.4 over random configurations.
_PANDA_KD = (20.0, 30.0, 20.0, 20.0, 3.0, 3.0, 1.0)  # N·m·s/rad


@dataclass(eq=False)
class GainsConfig(_Table):
    """``[gains]``: PD+g pre-stabilizing gains, ``τ = K_P (q_v − q) − K_D q̇ + g(q)``.

    kp: diagonal of K_P per joint, N·m/rad, all > 0.
    kd: diagonal of K_D per joint, N·m·s/rad, all > 0, same length as kp.
    """

    _table: ClassVar[str] = "gains"
    _checks: ClassVar[dict[str, Any]] = {"kp": _gain_array, "kd": _gain_array}

    # See _PANDA_KP / _PANDA_KD: literature stiffness, gentle enough for torque
    # limits of 87/12 N·m, with about critical damping.
    kp: np.ndarray = field(default_factory=lambda: np.array(_PANDA_KP))
    kd: np.ndarray = field(default_factory=lambda: np.array(_PANDA_KD))

    def _check(self) -> None:
        if self.kp.shape != self.kd.shape:
            raise ValueError(
                f"[gains] kp and kd must have the same length, got {self.kp.size} "
                f"and {self.kd.size}"
            )

    @property
    def nq(self) -> int:
        """Number of joints the gains are for."""
        return int(self.kp.size)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GainsConfig):
            return NotImplemented
        return bool(np.array_equal(self.kp, other.kp) and np.array_equal(self.kd, other.kd))

    def __repr__(self) -> str:
        return f"GainsConfig(kp={self.kp.tolist()}, kd={self.kd.tolist()})"


@dataclass
class PredictionConfig(_Table):
    """``[prediction]``: closed-loop rollout used by the dynamic safety margin.

    horizon: prediction time T, s, > 0.
    dt: integration step, s, 0 < dt <= horizon; N = round(horizon / dt) steps.
    mode: "exact" checks every sample and every pair (the definition);
        "fast" may skip work but is provably conservative (its Δ is never
        larger than the exact one).
    distance_stride: int >= 1; in "fast" mode the distance constraints are
        checked every ``distance_stride`` samples (with a conservative bound on
        the motion in between).  Ignored in "exact" mode.
    """

    _table: ClassVar[str] = "prediction"
    _checks: ClassVar[dict[str, Any]] = {
        "horizon": _positive,
        "dt": _positive,
        "mode": _mode,
        "distance_stride": _positive_int,
    }

    # 0.5 s covers several closed-loop time constants of the default gains
    # (slowest joints ω_n ≈ 10–15 rad/s), so the transient has mostly settled
    # by the end and the terminal condition is not overly restrictive.
    horizon: float = 0.5
    # 1 ms: the rate of the control loop; symplectic Euler is stable with a
    # wide margin at that step for the default gains (ω_n·dt ≪ 1).
    dt: float = 1e-3
    # "fast" by default: provably never above the exact margin (tested on random
    # states), ~1.6x cheaper on the benchmark scene, which is what lets the whole
    # governor step fit a 1 kHz tick. On random states of the benchmark scene its Δ is
    # the exact one's median x0.99 (p10 x0.64): the arm is at most a little slower near
    # obstacles. "exact" computes the definition itself (analysis, references).
    mode: str = "fast"
    # 10 samples = 10 ms between distance checks in fast mode: ~10x fewer
    # distance queries, while the conservative motion bound added in between
    # stays at the centimetre scale at the arm's speeds.
    distance_stride: int = 10

    def _check(self) -> None:
        if self.dt > self.horizon:
            raise ValueError(
                f"[prediction] dt must be <= horizon, got dt = {self.dt:g}, "
                f"horizon = {self.horizon:g}"
            )

    @property
    def horizon_steps(self) -> int:
        """N = round(horizon / dt), the number of integration steps."""
        return int(round(self.horizon / self.dt))


@dataclass
class TerminalConfig(_Table):
    """``[terminal]``: invariance condition ``Δ_E = κ_E (E_max − E_N)`` on the
    closed-loop energy ``E = ½ q̇ᵀ M q̇ + ½ (q_v − q)ᵀ K_P (q_v − q)`` at the
    last sample.

    kappa: rad/(J·s), > 0.
    energy_max: J, a number > 0, or "auto": the largest energy level whose
        sublevel set provably respects the joint-range and obstacle constraints
        around q_v (Lyapunov threshold), computed by the DSM.
    """

    _table: ClassVar[str] = "terminal"
    _checks: ClassVar[dict[str, Any]] = {"kappa": _positive, "energy_max": _energy}

    # The automatic threshold on the Panda is small: 0.33 J at the ready pose in free
    # space (bounded by the self pairs, (d − δ)² / (2 L_s)), 0.07 J in the benchmark
    # scene (bounded by the obstacles), far less where shapes are a few cm apart.
    # 50 rad/(J·s) gives Δ ≈ 1 rad/s
    # with 0.02 J of headroom and still ~0.3 rad/s in those folded postures; with
    # 1 rad/(J·s) the reference would crawl at a few centiradians per second.
    kappa: float = 50.0
    # "auto": the threshold adapts to q_v and to the scene instead of a fixed
    # guess that is either too small (stalls) or too large (not invariant).
    energy_max: Union[float, str] = "auto"


@dataclass
class TorqueConfig(_Table):
    """``[torque]``: actuator saturation ``τ_min ≤ τ̂ ≤ τ_max``.

    kappa: rad/(N·m·s), > 0.  delta: safety margin, N·m, >= 0.
    """

    _table: ClassVar[str] = "torque"
    _checks: ClassVar[dict[str, Any]] = {"kappa": _positive, "delta": _nonnegative}

    # The binding limits are the Panda wrist's 12 N·m; a 5 N·m margin is a
    # comfortable part of that, and 0.2·5 = 1 rad/s.
    kappa: float = 0.2
    # 1 N·m: above the torque sensing noise and model error of a Panda, small
    # against the 12 N·m wrist limit.
    delta: float = 1.0


@dataclass
class JointPositionConfig(_Table):
    """``[joint_position]``: operating region ``q_min ≤ q̂ ≤ q_max``.

    kappa: 1/s, > 0.  delta: safety margin, rad, >= 0.
    """

    _table: ClassVar[str] = "joint_position"
    _checks: ClassVar[dict[str, Any]] = {"kappa": _positive, "delta": _nonnegative}

    # Panda ranges are ~3.5–5.9 rad; 0.5 rad from the nearest limit is
    # comfortable, and 2·0.5 = 1 rad/s.
    kappa: float = 2.0
    # 0.05 rad ≈ 3°: keeps clear of the hardware end stops / the libfranka
    # safety reflexes close to the limits.
    delta: float = 0.05


@dataclass
class JointSpeedConfig(_Table):
    """``[joint_speed]``: ``|q̂̇_i| ≤ q̇_max,i``.

    kappa: dimensionless (rad/s of Δ per rad/s of margin), > 0.
    delta: safety margin, rad/s, >= 0.
    """

    _table: ClassVar[str] = "joint_speed"
    _checks: ClassVar[dict[str, Any]] = {"kappa": _positive, "delta": _nonnegative}

    # Limits are 2.175–2.61 rad/s; a 1 rad/s margin is comfortable, and
    # 1·1 = 1 rad/s.
    kappa: float = 1.0
    # 0.1 rad/s ≈ 5% of the limit: room for velocity estimation noise.
    delta: float = 0.1


@dataclass
class EESpeedConfig(_Table):
    """``[ee_speed]``: Cartesian end-effector speed ``‖v‖ ≤ v_max``, ``‖ω‖ ≤ ω_max``.

    kappa: rad per m (linear margin in m/s) and dimensionless (angular margin
        in rad/s), > 0; one gain for both.
    v_max: m/s, > 0.  omega_max: rad/s, > 0.
    delta_linear: m/s, 0 <= delta_linear < v_max.
    delta_angular: rad/s, 0 <= delta_angular < omega_max.
    """

    _table: ClassVar[str] = "ee_speed"
    _checks: ClassVar[dict[str, Any]] = {
        "kappa": _positive,
        "v_max": _positive,
        "omega_max": _positive,
        "delta_linear": _nonnegative,
        "delta_angular": _nonnegative,
    }

    # A 0.5 m/s (or 0.5 rad/s) margin is comfortable against 1.7 m/s /
    # 2.5 rad/s, and 2·0.5 = 1 rad/s.
    kappa: float = 2.0
    # Franka's documented Cartesian limits.
    v_max: float = 1.7
    omega_max: float = 2.5
    # 0.05 m/s ≈ 3% and 0.1 rad/s = 4% of the limits: room for estimation
    # noise in J(q) q̇.
    delta_linear: float = 0.05
    delta_angular: float = 0.1

    def _check(self) -> None:
        if not self.delta_linear < self.v_max:
            raise ValueError(
                f"[ee_speed] delta_linear must be < v_max, got delta_linear = "
                f"{self.delta_linear:g}, v_max = {self.v_max:g}"
            )
        if not self.delta_angular < self.omega_max:
            raise ValueError(
                f"[ee_speed] delta_angular must be < omega_max, got delta_angular = "
                f"{self.delta_angular:g}, omega_max = {self.omega_max:g}"
            )


class _DistanceClass(_Table):
    """A distance class: gain κ, safety margin δ and the navigation field's influence
    margin ζ > δ."""

    _checks: ClassVar[dict[str, Any]] = {"kappa": _positive, "delta": _nonnegative, "zeta": _positive}

    def _check(self) -> None:
        self._zeta_above_delta()


@dataclass
class ObstaclesConfig(_DistanceClass):
    """``[obstacles]``: signed distance robot–obstacle ≥ 0 (walls, spheres,
    cylinders, capsules, boxes).

    kappa: rad/(m·s), > 0 (DSM).
    delta: safety margin, m, >= 0 (DSM and NF).
    zeta: influence margin of the NF repulsion, m, > delta.
    """

    _table: ClassVar[str] = "obstacles"

    # 0.1 m of clearance is comfortable for an arm link, and 10·0.1 = 1 rad/s.
    kappa: float = 10.0
    # 1 cm: covers the modelling error of the URDF collision primitives.
    delta: float = 0.01
    # 15 cm: about a link's diameter, so the repulsion starts early enough to
    # steer around an obstacle without affecting free-space motion.
    zeta: float = 0.15


@dataclass
class SelfCollisionConfig(_DistanceClass):
    """``[self_collision]``: signed distance between non-adjacent robot shapes ≥ 0.

    kappa: rad/(m·s), > 0.  delta: m, >= 0.  zeta: NF influence margin, m, > delta.
    """

    _table: ClassVar[str] = "self_collision"

    # Self distances are small by construction (links pass a few cm apart in
    # normal postures): a 5 cm margin is comfortable, and 20·0.05 = 1 rad/s.
    kappa: float = 20.0
    # 5 mm: the URDF collision capsules are already conservative.
    delta: float = 0.005
    # 5 cm: act only when two links are actually closing on each other, so
    # that ordinary folded postures are not pushed around.
    zeta: float = 0.05


@dataclass
class HumansConfig(_DistanceClass):
    """``[humans]``: signed distance robot–human ≥ 0 (moving obstacles).

    kappa: rad/(m·s), > 0.  delta: m, >= 0.  zeta: NF influence margin, m, > delta.
    approach_speed: m/s, >= 0: bound on how fast a human may approach during
        one prediction; the DSM shrinks the distance by ``approach_speed · t``.
        0 is the seed paper's assumption (held still within a prediction);
        ISO 13855 uses 1.6 m/s for walking.
    """

    _table: ClassVar[str] = "humans"
    _checks: ClassVar[dict[str, Any]] = {**_DistanceClass._checks, "approach_speed": _nonnegative}

    # Deliberately slower near people than near static obstacles: Δ reaches
    # 1 rad/s only with ~0.33 m of clearance (3·0.33 ≈ 1 rad/s).
    kappa: float = 3.0
    # 5 cm: covers the error of skeleton tracking and of the capsule model.
    delta: float = 0.05
    # 30 cm: start steering away well before contact.
    zeta: float = 0.3
    # 0: the seed's static assumption within a prediction (set 1.6 for ISO 13855).
    approach_speed: float = 0.0


@dataclass
class NavigationConfig(_Table):
    """``[navigation]``: navigation field ρ = ρ_att + ρ_rep + ρ_circ at q_v.

    eta: smoothing radius of the attraction, rad, > 0.
    zeta_q: influence margin of the joint-range repulsion, rad, > delta_q.
    delta_q: static safety margin of the joint ranges, rad, >= 0 (keep it
        >= joint_position.delta so that q_v settles where the DSM admits it).
    circulation: gain of the vortex term near obstacles, >= 0; 0 disables it.
    """

    _table: ClassVar[str] = "navigation"
    _checks: ClassVar[dict[str, Any]] = {
        "eta": _positive,
        "zeta_q": _positive,
        "delta_q": _nonnegative,
        "circulation": _nonnegative,
    }

    # 0.05 rad ≈ 3°: below it the attraction is proportional, so q_v lands on
    # q_r without chattering; above it ρ_att has unit norm.
    eta: float = 0.05
    # 0.3 rad ≈ 17°: repulsion from a joint limit starts a few degrees before
    # reaching it, small against the 3.5–5.9 rad ranges.
    zeta_q: float = 0.3
    # Same as joint_position.delta: the steady states the NF admits are the
    # ones the DSM admits.
    delta_q: float = 0.05
    # 0.5: half the strength of a saturated repulsion — enough to slide off a
    # saddle behind an obstacle, small enough not to dominate the attraction.
    circulation: float = 0.5

    def _check(self) -> None:
        self._zeta_above_delta("zeta_q", "delta_q")


_TABLES: dict[str, type[_Table]] = {
    "gains": GainsConfig,
    "prediction": PredictionConfig,
    "terminal": TerminalConfig,
    "torque": TorqueConfig,
    "joint_position": JointPositionConfig,
    "joint_speed": JointSpeedConfig,
    "ee_speed": EESpeedConfig,
    "obstacles": ObstaclesConfig,
    "self_collision": SelfCollisionConfig,
    "humans": HumansConfig,
    "navigation": NavigationConfig,
}


# --------------------------------------------------------------------------
# Config
# --------------------------------------------------------------------------


def _table_field(name: str):
    return field(default_factory=_TABLES[name])


@dataclass
class Config:
    """All settings of the governor; ``Config()`` gives Panda defaults.

    Each attribute is one table (see the module docstring).  A table may also
    be given as a dict of keys at construction, e.g.
    ``Config(torque={"kappa": 0.5})``; missing keys keep their defaults.
    """

    gains: GainsConfig = _table_field("gains")
    prediction: PredictionConfig = _table_field("prediction")
    terminal: TerminalConfig = _table_field("terminal")
    torque: TorqueConfig = _table_field("torque")
    joint_position: JointPositionConfig = _table_field("joint_position")
    joint_speed: JointSpeedConfig = _table_field("joint_speed")
    ee_speed: EESpeedConfig = _table_field("ee_speed")
    obstacles: ObstaclesConfig = _table_field("obstacles")
    self_collision: SelfCollisionConfig = _table_field("self_collision")
    humans: HumansConfig = _table_field("humans")
    navigation: NavigationConfig = _table_field("navigation")

    TABLES: ClassVar[tuple[str, ...]] = tuple(_TABLES)

    def __setattr__(self, name: str, value: Any) -> None:
        cls = _TABLES.get(name)
        if cls is None:
            raise AttributeError(_unknown_keys_message("table", [name], list(_TABLES), ""))
        if isinstance(value, Mapping):
            value = cls.from_dict(value)
        elif not isinstance(value, cls):
            raise ValueError(
                f"[{name}] must be a {cls.__name__} or a table (a mapping of keys), "
                f"got {_show(value)} ({type(value).__name__})"
            )
        object.__setattr__(self, name, value)

    # -- construction / export ------------------------------------------------

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> "Config":
        """Build a Config from a nested dict ``{table: {key: value}}``; every
        table and key is optional.  Unknown tables or keys raise ValueError."""
        return cls()._merged(d)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Nested dict of plain Python values (lists for arrays), complete:
        every table and key, in TOML order."""
        return {name: getattr(self, name).to_dict() for name in _TABLES}

    @classmethod
    def from_toml(cls, path: Union[str, os.PathLike]) -> "Config":
        """Read a TOML file; every table and key is optional."""
        with open(path, "rb") as f:
            try:
                data = _toml_reader.load(f)
            except _toml_reader.TOMLDecodeError as exc:
                raise ValueError(f"{os.fspath(path)}: invalid TOML: {exc}") from exc
        try:
            return cls.from_dict(data)
        except ValueError as exc:
            raise ValueError(f"{os.fspath(path)}: {exc}") from exc

    def to_toml(self, path: Union[str, os.PathLike]) -> None:
        """Write every table and key to a TOML file; ``from_toml`` reads it back
        to an equal Config (floats are written exactly)."""
        text = "# erg configuration (SI units, radians)\n" + tomli_w.dumps(self.to_dict())
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)

    def updated(self, overrides: Mapping[str, Any] | None) -> "Config":
        """A copy with a nested dict of overrides ``{table: {key: value}}``
        applied; the original is left unchanged.  Keys not mentioned keep this
        config's values.  Raises ValueError like :meth:`from_dict`."""
        return self._merged(overrides)

    def copy(self) -> "Config":
        """An independent deep copy."""
        return self._merged(None)

    def _merged(self, overrides: Mapping[str, Any] | None) -> "Config":
        if overrides is None:
            overrides = {}
        if not isinstance(overrides, Mapping):
            raise ValueError(
                f"configuration must be a mapping of tables, got {_show(overrides)} "
                f"({type(overrides).__name__})"
            )
        unknown = [str(k) for k in overrides if k not in _TABLES]
        if unknown:
            raise ValueError(_unknown_keys_message("table", unknown, list(_TABLES), ""))
        tables = {
            name: cls.from_dict(overrides.get(name), base=getattr(self, name))
            for name, cls in _TABLES.items()
        }
        return Config(**tables)

    # -- derived values and checks -------------------------------------------

    @property
    def horizon_steps(self) -> int:
        """N = round(prediction.horizon / prediction.dt)."""
        return self.prediction.horizon_steps

    def check_robot(self, robot: Any) -> None:
        """Raise ValueError unless the gains fit the robot.

        ``robot`` is a joint count or an object with ``nq`` (an ``erg.Robot``).
        The gain arrays must have ``nq`` entries.  For a robot object, the
        torque, joint-position and joint-speed safety margins must also leave
        an admissible set on every joint (those of its ``tau_max``, ``q_min``,
        ``q_max``, ``dq_max`` that it has).
        """
        nq = getattr(robot, "nq", robot)
        if not isinstance(nq, numbers.Integral) or isinstance(nq, (bool, np.bool_)) or nq < 1:
            raise ValueError(f"check_robot: expected a joint count >= 1 or a robot, got {_show(robot)}")
        nq = int(nq)
        for key in ("kp", "kd"):
            n = getattr(self.gains, key).size
            if n != nq:
                raise ValueError(f"[gains] {key} has {n} entries, the robot has {nq} joints")
        if robot is nq or isinstance(robot, numbers.Integral):
            return

        def arr(name: str):
            value = getattr(robot, name, None)
            if value is None:
                return None
            a = np.asarray(value, dtype=np.float64).reshape(-1)
            return a if a.size == nq else None

        tau_max = arr("tau_max")
        if tau_max is not None:
            j = int(np.argmin(tau_max))
            if not self.torque.delta < tau_max[j]:
                raise ValueError(
                    f"[torque] delta = {self.torque.delta:g} N·m leaves no admissible torque "
                    f"on joint {j + 1} (tau_max {tau_max[j]:g} N·m)"
                )
        q_min, q_max = arr("q_min"), arr("q_max")
        if q_min is not None and q_max is not None:
            half = 0.5 * (q_max - q_min)
            j = int(np.argmin(half))
            for table, key, delta in (
                ("joint_position", "delta", self.joint_position.delta),
                ("navigation", "delta_q", self.navigation.delta_q),
            ):
                if not delta < half[j]:
                    raise ValueError(
                        f"[{table}] {key} = {delta:g} rad leaves no admissible position on "
                        f"joint {j + 1} (range {q_min[j]:g} to {q_max[j]:g} rad)"
                    )
        dq_max = arr("dq_max")
        if dq_max is not None:
            j = int(np.argmin(dq_max))
            if not self.joint_speed.delta < dq_max[j]:
                raise ValueError(
                    f"[joint_speed] delta = {self.joint_speed.delta:g} rad/s leaves no "
                    f"admissible speed on joint {j + 1} (dq_max {dq_max[j]:g} rad/s)"
                )
