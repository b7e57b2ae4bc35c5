"""Checks of scenario-file fields: each takes (value, field name) and returns the value
normalized, or raises :class:`FieldError` naming the field; and the two pose forms (a
table ``{xyz, rpy}`` or a 4x4 rigid transform)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..config import unknown_keys_message
from ..ik import validate_pose

__all__ = ["FieldError", "array", "choice", "list_of_tables", "nonnegative", "point", "pose_matrix", "pose_xyzrpy",
           "positive", "positive_point", "real", "rpy_matrix", "rpy_of", "string", "table"]


class FieldError(ValueError):
    """A field error ("scenario <field> <problem>"); ``erg.scenarios.load`` adds the file name."""

    def __init__(self, field: str, problem: str):
        super().__init__(f"scenario {field} {problem}")


def real(x: Any, field: str) -> float:
    if not isinstance(x, numbers.Real) or isinstance(x, bool):
        raise FieldError(field, f"must be a number, got {x!r}")
    if not math.isfinite(x):
        raise FieldError(field, f"must be finite, got {x!r}")
    return float(x)


def positive(x: Any, field: str) -> float:
    v = real(x, field)
    if not v > 0.0:
        raise FieldError(field, f"must be > 0, got {x!r}")
    return v


def nonnegative(x: Any, field: str) -> float:
    v = real(x, field)
    if not v >= 0.0:
        raise FieldError(field, f"must be >= 0, got {x!r}")
    return v


def array(x: Any, field: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.array(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise FieldError(field, f"must be an array of numbers of shape {shape}, got {x!r}") from None
    if isinstance(x, (str, bool)) or a.shape != shape:
        raise FieldError(field, f"must be an array of numbers of shape {shape}, got {x!r}")
    if not np.all(np.isfinite(a)):
        raise FieldError(field, f"must be finite, got {a.tolist()}")
    return a


def point(x: Any, field: str) -> np.ndarray:
    return array(x, field, (3,))


def positive_point(x: Any, field: str) -> np.ndarray:
    a = point(x, field)
    if not np.all(a > 0.0):
        raise FieldError(field, f"must be > 0 on every axis, got {a.tolist()}")
    return a


def string(x: Any, field: str) -> str:
    if not isinstance(x, str):
        raise FieldError(field, f"must be a string, got {x!r}")
    return x


def choice(x: Any, field: str, choices: tuple[str, ...]) -> str:
    if x not in choices:
        raise FieldError(field, f"must be {' or '.join(repr(c) for c in choices)}, got {x!r}")
    return x


def table(x: Any, field: str, known: tuple[str, ...], required: tuple[str, ...] = ()) -> Mapping:
    if not isinstance(x, Mapping):
        raise FieldError(field, f"must be a table, got {x!r}")
    unknown = [str(k) for k in x if k not in known]
    if unknown:
        raise ValueError("scenario " + unknown_keys_message("key", unknown, list(known), f" in {field}"))
    missing = [k for k in required if k not in x]
    if missing:
        raise FieldError(field, f"is missing the required key {missing[0]!r}")
    return x


def list_of_tables(x: Any, field: str) -> list:
    if not isinstance(x, list) or not all(isinstance(e, Mapping) for e in x):
        raise FieldError(field, f"must be an array of tables ([[{field}]]), got {x!r}")
    return x


def rpy_matrix(rpy) -> np.ndarray:
    """Rotation (3, 3) of roll-pitch-yaw angles (rad), URDF convention Rz(y) Ry(p) Rx(r)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rpy_of(R: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw (3,) of a rotation (3, 3), the inverse of :func:`rpy_matrix`."""
    return np.array(
        [math.atan2(R[2, 1], R[2, 2]), math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2])), math.atan2(R[1, 0], R[0, 0])]
    )


def pose_xyzrpy(x: Any, field: str) -> np.ndarray:
    """A pose, as a table {xyz, rpy} or a 4x4 rigid transform, to (6,) [xyz, rpy].

    The 6-vector is what motion waypoints interpolate; :func:`pose_matrix` maps it back."""
    if isinstance(x, Mapping):
        table(x, field, ("xyz", "rpy"), ("xyz",))
        rpy = point(x.get("rpy", (0.0, 0.0, 0.0)), f"{field}.rpy")
        return np.concatenate((point(x["xyz"], f"{field}.xyz"), rpy))
    try:
        T = validate_pose(array(x, field, (4, 4)))
    except FieldError:
        raise FieldError(field, f"must be a table {{xyz, rpy}} or a 4x4 rigid transform, got {x!r}") from None
    except ValueError as exc:
        raise FieldError(field, f"is not a rigid transform: {exc}") from None
    return np.concatenate((T[:3, 3], rpy_of(T[:3, :3])))


def pose_matrix(xyzrpy: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(xyzrpy[3:])
    T[:3, 3] = xyzrpy[:3]
    return T
