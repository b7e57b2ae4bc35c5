"""Input checks shared by the Python modules."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, TypeVar

import numpy as np

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 fallback
    import tomli as _toml  # type: ignore[no-redef]

T = TypeVar("T")


def parse_toml_file(path: Path, parse: Callable[[dict[str, Any]], T]) -> T:
    """``parse(data)`` of the TOML file ``path``: every failure a ValueError that starts
    with the path — unreadable, invalid TOML, or what ``parse`` raised."""
    try:
        data = _toml.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read: {exc}") from None
    except _toml.TOMLDecodeError as exc:
        raise ValueError(f"{path}: invalid TOML: {exc}") from None
    try:
        return parse(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def joint_vector(x, n: int, name: str) -> np.ndarray:
    """``x`` as a fresh finite float64 (n,) array, or ValueError naming ``name``."""
    try:
        v = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be an array of {n} numbers: {exc}") from None
    if v.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {v.shape}")
    if not np.isfinite(v).all():  # the method: np.all's dispatch costs ~1 µs a call
        raise ValueError(f"{name} contains NaN or infinite entries")
    return v
