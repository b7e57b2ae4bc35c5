"""Input checks shared by the Python modules."""

from __future__ import annotations

import numpy as np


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
