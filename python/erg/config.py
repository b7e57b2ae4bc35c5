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
    [navigation]      # eta (rad), zeta_q (rad), delta_q (rad), circulation,
                      # target_relative, margin_growth
    [governor]        # dt_max (s)
    [planner]         # enabled, clearance (m), time_budget (s), step (rad), stall_window (s),
                      # stall_motion (rad), stall_distance (rad), switch_radius (rad)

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
    "GovernorConfig",
    "PlannerConfig",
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


def _bool(table: str, key: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(
            f"[{table}] {key} must be true or false, got {_show(value)} ({type(value).__name__})"
        )
    return bool(value)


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


def _bool(table: str, key: str, value: Any) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"[{table}] {key} must be true or false, got {_show(value)} ({type(value).__name__})")
    return bool(value)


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


def unknown_keys_message(kind: str, names: list[str], known: list[str], where: str) -> str:
    """The message for unknown ``names`` of a ``kind`` ("key", "table") found ``where``:
    each named, the closest known one suggested, the known ones listed."""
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
                unknown_keys_message("key", [name], list(type(self)._checks), f" in [{self._table}]")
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
                unknown_keys_message("key", [str(k) for k in unknown], known, f" in [{cls._table}]")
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


# Defaults of the gains, from benches/tune_defaults.py (speed against safety under the
# scenario plant's mismatch). Damping is bounded by the 1 ms loop: with joint 2 near 0 the
# axes of joints 1 and 3 line up and their counter-rotation moves almost no mass, so
# dt·λ_max(M⁻¹K_D) is large there (1.46 with K_D,1 = K_D,3 = 20). A damper whose velocity
# is measured one tick late (the scenario plant's delay; v ← v − a·v_prev, a = dt·λ) is
# stable only for a < 1: at 20 that mode blew up to 3× the joint-speed limit. Joints 1
# and 3 are damped at 10 (a = 0.76 over random configurations with joint 2 near 0);
# joints 2 and 4 do not enter that mode and are damped about critically at mid-range
# inertias (M_22 ≈ 1.5, M_44 ≈ 1 kg·m²); the wrist as before (joint 7 is over-damped at
# 1 and cannot take more). Stiffness: with K_D bounded, the swing a joint is left with
# when q_v stops (the lag K_D/K_P · q̇ and the other joints' coupling torques over K_P)
# shrinks as 1/K_P while its decay rate K_D/2M stays, so the proximal joints are stiff:
# the time-to-target fell from 2.3 to 1.9× the time-optimal bound (median) against the
# previous (120, 120, 120, 100) / (20, 30, 20, 20). Stiffer joints also shrink the static
# offset of an undeclared payload (K_P⁻¹ J_pᵀ m g) and its energy, which the terminal
# condition sees (E_N ≤ E_max ≈ 0.1 J); symplectic Euler at 1 ms stays well inside its
# stability bound (dt·λ(M⁻¹K_D) < 2 without delay; ω·dt ≤ 0.2 for the stiffness).
_PANDA_KP = (400.0, 300.0, 300.0, 250.0, 50.0, 45.0, 15.0)  # N·m/rad
_PANDA_KD = (10.0, 40.0, 10.0, 30.0, 3.0, 3.0, 1.0)  # N·m·s/rad


@dataclass(eq=False)
class GainsConfig(_Table):
    """``[gains]``: PD+g pre-stabilizing gains, ``τ = K_P (q_v − q) − K_D q̇ + g(q)``.

    kp: diagonal of K_P per joint, N·m/rad, all > 0.
    kd: diagonal of K_D per joint, N·m·s/rad, all > 0, same length as kp.
    """

    _table: ClassVar[str] = "gains"
    _checks: ClassVar[dict[str, Any]] = {"kp": _gain_array, "kd": _gain_array}

    # See _PANDA_KP / _PANDA_KD: stiff proximal joints, damping bounded by the 1 ms
    # loop's delay on joints 1 and 3.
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
    # 150 rad/(J·s) gives Δ ≈ 3 rad/s
    # with 0.02 J of headroom and still ~1 rad/s in those folded postures; with
    # 1 rad/(J·s) the reference would crawl at a few centiradians per second.
    kappa: float = 150.0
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

    # The binding limits are the Panda wrist's 12 N·m: Δ = 3 rad/s with a 5 N·m
    # margin. All the κ are 3× what puts κ·margin at 1 rad/s with a comfortable
    # margin: at 1× the arm used at most ~40 % of any limit and took 2.3–2.9× the
    # time-optimal bound; 3× takes ~1.9× and stays within every limit under the
    # scenario plant's full mismatch; 4× gains little more (benches/tune_defaults.py).
    # Discrete-time bound: one step changes the torque by at most
    # K_P·dt·κ·margin (0.24·margin at K_P = 400): below the margin itself.
    kappa: float = 0.6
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

    # Panda ranges are ~3.5–5.9 rad: Δ = 3 rad/s at 0.5 rad from the nearest
    # limit (3× the 1 rad/s rule, see [torque]).
    kappa: float = 6.0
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

    # Limits are 2.175–2.61 rad/s: Δ = 3 rad/s with a 1 rad/s margin, so q_v's
    # fastest joint can approach the limit (Δ is that joint's speed, see
    # erg.navigation's σ); at rest Δ ≤ 3·2.075 ≈ 6 rad/s, 6 mrad per 1 ms tick.
    kappa: float = 3.0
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

    # Δ = 1.5 rad/s with a 0.5 m/s (or 0.5 rad/s) margin against 1.7 m/s /
    # 2.5 rad/s: half the other classes' 3×. The angular limit is what limits random
    # joint moves most, and at 6 (3×) an undeclared 1 kg payload took the hand to
    # 1.003× its angular limit (tests/test_governor.py): the prediction's error on the
    # hand's speed is larger than delta_angular there.
    kappa: float = 3.0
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

    # Δ = 3 rad/s with 0.1 m of clearance. Discrete-time bound: one step
    # changes a distance by at most ~1.5 m/rad · dt·κ·margin = 0.05·margin.
    kappa: float = 30.0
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
    # normal postures): Δ = 3 rad/s with a 5 cm margin.
    kappa: float = 60.0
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
    target_relative: take the influence margins of the joint sides and of the robot–obstacle
        and self pairs from the target's own clearance (never more than the class's ζ, the
        people's never), so that an admissible target inside ζ is reached exactly.
    margin_growth: β >= 0, how fast a reduced pair margin grows back to the class's ζ
        away from the target: ``ζ_j = min(ζ_c, d_j(q_r) + β ‖∇d_j‖ max(‖q_r − q_v‖ − η, 0))``.
    """

    _table: ClassVar[str] = "navigation"
    _checks: ClassVar[dict[str, Any]] = {
        "eta": _positive,
        "zeta_q": _positive,
        "delta_q": _nonnegative,
        "circulation": _nonnegative,
        "target_relative": _bool,
        "margin_growth": _nonnegative,
    }

    # 1 mrad: ρ_att has unit norm until q_v is within a step or two of q_r, where the
    # governor lands it exactly. A larger η only slows the last approach: q_v then
    # creeps in exponentially at the rate σ·Δ/η, which near obstacles (Δ of a few
    # 0.01 rad/s) takes seconds (benches/tune_defaults.py).
    eta: float = 1e-3
    # 0.3 rad ≈ 17°: repulsion from a joint limit starts a few degrees before
    # reaching it, small against the 3.5–5.9 rad ranges.
    zeta_q: float = 0.3
    # Same as joint_position.delta: the steady states the NF admits are the
    # ones the DSM admits.
    delta_q: float = 0.05
    # 0.5: half the strength of a saturated repulsion — enough to slide off a
    # saddle behind an obstacle, small enough not to dominate the attraction.
    circulation: float = 0.5
    # On: with the class margins an admissible target within ζ of a constraint is not an
    # equilibrium, and q_v stops short of it by about η × the repulsion.
    target_relative: bool = True
    # 1: a pair's margin is reduced only where its distance could, to first order, still
    # fall to the target's on the straight way there; elsewhere the class margin holds.
    margin_growth: float = 1.0

    def _check(self) -> None:
        self._zeta_above_delta("zeta_q", "delta_q")


@dataclass
class GovernorConfig(_Table):
    """``[governor]``: the reference update ``q_v ← q_v + dt·Δ·ρ`` of ``Governor.step``.

    dt_max: longest step, s, > 0. A step given a longer ``dt`` (a late tick, a stalled
        loop) moves ``q_v`` exactly as a step of ``dt_max`` would, and says so in
        ``info["dt_clamped"]``; a loop whose nominal period is longer must raise it.
    deceleration: rad/s², > 0: the attraction's speed ``Δ`` (of the joint farthest from
        ``q_r``) is capped at ``√(2·deceleration·|q_r − q_v|∞)``, so that ``q_v`` comes to
        rest on the target in finite time instead of stopping there at full speed.
    """

    _table: ClassVar[str] = "governor"
    _checks: ClassVar[dict[str, Any]] = {"dt_max": _positive, "deceleration": _positive}

    # 2 ms: two ticks of the nominal 1 kHz loop, so one lost packet still runs at its
    # true length. A longer stall has nothing to catch up (the reference was held while
    # the loop stalled), and a longer step is unsafe: Δ = κ_c·margin_c comes from the
    # tick's state, so one step removes up to κ_c·L_c·dt of the margin it was computed
    # from (L_c: the margin's sensitivity to q_v), a fraction that grows with dt. With
    # the defaults that is 0.024 per ms for torque (K_P ≤ 120 N·m/rad, κ = 0.2) and
    # about 0.013 per ms for joint speed (the predicted wrist speed moves ~13 rad/s per
    # rad of q_v); the scenario "reach" (torque κ = 5) already removes 0.6 per ms, so
    # a step beyond twice the tick the κ_c were tuned at would overshoot its margin.
    dt_max: float = 2e-3
    # 2 rad/s²: q_v brakes over the last ~0.1 rad (from the ~0.7 rad/s a random move
    # cruises at), about the PD lag K_D/K_P·q̇ of joint 2; the free-space time-to-target
    # fell from 2.24× to 1.96× the time-optimal bound (median; benches/tune_defaults.py:
    # 1 and 3 rad/s² are slower, the landing wastes less than either).
    deceleration: float = 2.0


@dataclass
class PlannerConfig(_Table):
    """``[planner]``: the joint-space planner the governor falls back on where the
    navigation field cannot make progress (see :mod:`erg.planner`).

    enabled: plan at all; false gives the field alone.
    clearance: m, > 0: what every waypoint and path edge keeps beyond the static
        margins δ (the edges leaving the start and reaching the goal keep at least
        half the endpoint's own clearance).
    time_budget: s, > 0: wall time of one plan (it runs in a background thread).
    pickup_delay: s, >= 0: a finished plan is taken up no earlier than this much
        step time (the sum of the steps' dt) after it was asked for. A simulation
        (``erg simulate``) waits for the plan at that moment and lifts the wall-clock
        budget, so that its runs are replayable bit for bit.
    step: rad, > 0: the longest edge the search grows at once.
    stall_window: s, > 0: q_v counts as stalled when it moved less than
        ``stall_motion`` (rad, > 0) over this long while still more than
        ``stall_distance`` (rad, > 0) from its target.
    switch_radius: rad, > 0: the governor aims at the next waypoint once q_v is this
        close to the current one.
    """

    _table: ClassVar[str] = "planner"
    _checks: ClassVar[dict[str, Any]] = {
        "enabled": _bool,
        "clearance": _positive,
        "time_budget": _positive,
        "pickup_delay": _nonnegative,
        "step": _positive,
        "stall_window": _positive,
        "stall_motion": _positive,
        "stall_distance": _positive,
        "switch_radius": _positive,
    }

    # On: without it a target behind a post or a local minimum of the field is a stall.
    # `erg simulate` waits for each plan at its pickup tick, so its runs stay replayable.
    enabled: bool = True
    # 3 cm beyond δ: room for the field's repulsion to leave the path's line a little
    # without the path hugging obstacles; narrow passages of the benchmark scene still fit.
    clearance: float = 0.03
    # 1 s: most plans in the benchmark scene take a few to a few hundred ms.
    time_budget: float = 1.0
    # 0.1 s: most plans are done by then, so a real loop rarely picks one up later than a
    # simulation does.
    pickup_delay: float = 0.1
    # 0.5 rad: the usual RRT range for an arm (a tenth of the joint ranges).
    step: float = 0.5
    # 0.2 s still, 1 mrad of motion, 0.01 rad from the target: a stall, not landing.
    stall_window: float = 0.2
    stall_motion: float = 1e-3
    stall_distance: float = 0.01
    # 0.1 rad: aim at the next waypoint before slowing down at this one.
    switch_radius: float = 0.1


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
    "governor": GovernorConfig,
    "planner": PlannerConfig,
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
    governor: GovernorConfig = _table_field("governor")
    planner: PlannerConfig = _table_field("planner")

    TABLES: ClassVar[tuple[str, ...]] = tuple(_TABLES)

    def __setattr__(self, name: str, value: Any) -> None:
        cls = _TABLES.get(name)
        if cls is None:
            raise AttributeError(unknown_keys_message("table", [name], list(_TABLES), ""))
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
            raise ValueError(unknown_keys_message("table", unknown, list(_TABLES), ""))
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
        ``q_max``, ``dq_max`` that it has), and, if it has ``mass_matrix``, the
        prediction must be numerically stable at ``prediction.dt`` (see
        :func:`check_prediction_stable`).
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
        if q_min is not None and q_max is not None and hasattr(robot, "mass_matrix"):
            check_prediction_stable(self.gains, self.prediction.dt, robot, q_min, q_max)


# Configurations at which the prediction's stability is checked, beside the middle of
# the joint ranges and the zero configuration: a fixed sequence, so that a config is
# accepted or refused the same way every time; 64 mass matrices and their eigenvalues
# take ~3 ms.
_STABILITY_SAMPLES = 64


def check_prediction_stable(gains: GainsConfig, dt: float, robot: Any, q_min, q_max) -> None:
    """Raise ValueError, naming the gain and its stable bound, if the DSM's symplectic
    Euler prediction of the PD closed loop diverges at step ``dt`` somewhere in the joint
    ranges.

    Near rest the predicted closed loop is ``q̈ = −M⁻¹(K_P e + K_D ė)`` (gravity cancels,
    the Coriolis term is second order). In the coordinates ``y = Lᵀe`` (``M = L Lᵀ``)
    its matrices ``A = L⁻¹K_P L⁻ᵀ`` and ``B = L⁻¹K_D L⁻ᵀ`` are symmetric, and every
    eigenvalue μ of one Euler step, with eigenvector y, solves the scalar step's
    equation ``(μ−1)² + dt·β(μ−1) + dt²·α·μ = 0`` for the Rayleigh quotients
    ``α = yᴴAy/yᴴy``, ``β = yᴴBy/yᴴy``; that is stable (|μ| < 1, Jury) iff
    ``dt²·α + 2·dt·β < 4``. So ``dt²·λ_max(K_P, M) + 2·dt·λ_max(K_D, M) < 4``
    (generalised eigenvalues) is sufficient, and necessary when one mode carries both
    maxima (a single dominant joint, as on a light wrist). It is checked at the middle
    of the ranges, at zero (clipped into them) and at 64 configurations spread over
    them (a fixed low-discrepancy sequence; infinite ranges sampled over ±π); a
    prediction that diverges elsewhere anyway is the DSM's to catch at run time.

    The gain named is the one the worst mode is most sensitive to (``k_j·x_j²`` of its
    eigenvector x, ``xᵀMx = 1``), and its bound is the largest value that passes with
    the other gains as given.
    """
    lo = np.where(np.isfinite(q_min), q_min, -math.pi)
    hi = np.where(np.isfinite(q_max), q_max, math.pi)
    samples = np.vstack([0.5 * (lo + hi), np.clip(0.0, lo, hi), lo + (hi - lo) * _low_discrepancy(_STABILITY_SAMPLES, lo.size)])
    mass = np.array([robot.mass_matrix(q) for q in samples])
    try:
        l_inv = np.linalg.inv(np.linalg.cholesky(mass))
    except np.linalg.LinAlgError:
        bad = next(q for q, m in zip(samples, mass) if not np.all(np.linalg.eigvalsh(m) > 0.0))
        raise ValueError(
            f"the robot's mass matrix is not positive definite at q = {_show(bad)} "
            "(a joint moves no mass?): its dynamics cannot be predicted"
        ) from None

    def reduced(k: np.ndarray) -> np.ndarray:  # L⁻¹ K L⁻ᵀ at every sample
        return (l_inv * k) @ l_inv.transpose(0, 2, 1)

    weight = {"kp": dt * dt, "kd": 2.0 * dt}
    unit = {"kp": "N·m/rad", "kd": "N·m·s/rad"}
    lam = {key: np.linalg.eigvalsh(reduced(getattr(gains, key)))[:, -1] for key in weight}
    phi = weight["kp"] * lam["kp"] + weight["kd"] * lam["kd"]
    s = int(np.argmax(phi))
    if phi[s] < 4.0:
        return

    def share(key: str) -> np.ndarray:  # each gain's part of its term at the worst sample
        k = getattr(gains, key)
        _, vectors = np.linalg.eigh(reduced(k)[s])
        x = l_inv[s].T @ vectors[:, -1]
        return weight[key] * k * x * x

    shares = {key: share(key) for key in weight}
    key = max(weight, key=lambda k: shares[k].max())
    other = "kd" if key == "kp" else "kp"
    j = int(np.argmax(shares[key]))
    gain = getattr(gains, key)

    def passes(g: float) -> bool:
        k = gain.copy()
        k[j] = g
        lam_j = np.linalg.eigvalsh(reduced(k))[:, -1]
        return bool(np.all(weight[key] * lam_j + weight[other] * lam[other] < 4.0))

    low, high = 0.0, float(gain[j])
    for _ in range(50):  # φ grows with every gain (K grows in the Loewner order)
        mid = 0.5 * (low + high)
        low, high = (mid, high) if passes(mid) else (low, mid)
    if low > 0.0 and passes(low):
        fix = f"{key}[{j}] must be below {_round_down(low)} {unit[key]} with the other gains as given"
    else:
        # Not this gain alone. Each gain alone must satisfy weight·k_i·(M⁻¹)_ii < 4 (a
        # diagonal entry of L⁻¹KL⁻ᵀ bounds its largest eigenvalue from below).
        m_inv_diag = np.einsum("sji,sji->si", l_inv, l_inv).max(axis=0)
        over = [
            f"{k}[{i}] = {getattr(gains, k)[i]:g} (must be below {_round_down(4.0 / (weight[k] * m_inv_diag[i]))})"
            for k in weight
            for i in range(m_inv_diag.size)
            if weight[k] * getattr(gains, k)[i] * m_inv_diag[i] >= 4.0
        ]
        fix = "too large on their own: " + ", ".join(over) if over else "the gains are too large together"
    names = getattr(robot, "joint_names", None)
    joint = f"joint {j + 1}" + (f", {names[j]}" if names is not None else "")
    raise ValueError(
        f"[gains] {key}[{j}] = {gain[j]:g} {unit[key]} ({joint}) makes the prediction diverge at "
        f"[prediction] dt = {dt:g} s: its symplectic Euler needs dt²·λ_max(M⁻¹K_P) + "
        f"2·dt·λ_max(M⁻¹K_D) < 4, and that is {phi[s]:.3g} at q = {_show(samples[s])}; "
        f"{fix}; or lower [prediction] dt"
    )


def _low_discrepancy(n: int, d: int) -> np.ndarray:
    """n points of [0, 1)^d, the R_d sequence (Roberts 2018): deterministic, and spread
    more evenly over the box than random samples."""
    g = 2.0
    for _ in range(60):  # g: the root > 1 of g^(d+1) = g + 1
        g = (1.0 + g) ** (1.0 / (d + 1))
    alpha = g ** -np.arange(1.0, d + 1.0)
    return (0.5 + np.outer(np.arange(1.0, n + 1.0), alpha)) % 1.0


def _round_down(x: float, digits: int = 3) -> str:
    """``x`` rounded down to ``digits`` significant digits, so that a bound shown is kept."""
    scale = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return f"{math.floor(x / scale) * scale:g}"
