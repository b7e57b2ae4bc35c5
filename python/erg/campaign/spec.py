"""The campaign spec: what an episode's scene, targets, people and plant are drawn from.

A spec is a TOML file with the tables of the built-in one (``default.toml`` next to this
module, :func:`default_spec`); a user's spec overrides any of its keys, the others keep
their built-in values. A range ``[lo, hi]`` is sampled uniformly (integer keys: ``lo..hi``
inclusive); a single number is fixed. ``[config]`` and ``[expect]`` are copied as they are
into every episode's scenario (their checks are the scenario's).
"""

from __future__ import annotations

import copy
import math
import numbers
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from .._checks import parse_toml_file
from ..config import unknown_keys_message

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 fallback
    import tomli as _toml  # type: ignore[no-redef]

__all__ = ["default_spec", "load_spec", "parse_spec"]

# How each key of the sampled tables is read: "range" (float or [lo, hi]), "int" (int or
# [lo, hi] of ints), "fraction" (in [0, 1]), "number" (>= 0), "count" (int >= 1), "bool",
# "point" (3 numbers, fixed), "engines" (a name or a list of names).
_KINDS: dict[str, dict[str, str]] = {
    "campaign": {"duration": "range"},
    "plant": {
        "engine": "engines", "payload_mass": "range", "payload_com": "point", "mass_scale": "range",
        "viscous": "range", "coulomb": "range", "armature": "range", "noise_q": "range",
        "noise_dq": "range", "delay_ticks": "int", "substeps": "int",
    },
    "scene": {
        "floor": "bool", "walls": "int", "spheres": "int", "cylinders": "int", "capsules": "int",
        "boxes": "int", "region_min": "point", "region_max": "point", "radius": "range",
        "length": "range", "half_extent": "range", "wall_distance": "range", "clearance": "number",
        "moving_fraction": "fraction", "speed": "range", "attempts": "count",
    },
    "initial": {"spread": "number"},
    "targets": {
        "count": "int", "pose_fraction": "fraction", "inadmissible_fraction": "fraction",
        "spread": "number", "clearance": "number", "attempts": "count",
    },
    "humans": {
        "count": "int", "speed": "range", "speed_bound": "number", "distance": "range",
        "min_distance": "number", "attempts": "count",
    },
}
# Copied into every scenario as they are.
_PASSED = ("config", "expect")


def default_spec() -> dict[str, Any]:
    """The built-in spec, parsed (a new dict each call)."""
    text = resources.files(__package__).joinpath("default.toml").read_text(encoding="utf-8")
    return parse_spec(_toml.loads(text), base={})


def load_spec(path: str | Path | None = None) -> dict[str, Any]:
    """The spec of the TOML file ``path`` over the built-in one (None: the built-in one).

    Raises:
        ValueError: an unreadable file, or a bad key or value (the message names both).
    """
    if path is None:
        return default_spec()
    return parse_toml_file(Path(path), parse_spec)


def parse_spec(data: Mapping[str, Any], base: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``data`` (a parsed spec) over ``base`` (default: the built-in spec), checked.

    Returns:
        The merged spec: every table of the built-in one, ranges as ``[lo, hi]`` lists,
        fixed numbers as they are, ``plant.engine`` as a list of names.

    Raises:
        ValueError: an unknown table or key, or a bad value, named ("spec plant.viscous ...").
    """
    spec = copy.deepcopy(dict(default_spec() if base is None else base))
    if not isinstance(data, Mapping):
        raise ValueError(f"spec must be a table, got {data!r}")
    tables = tuple(_KINDS) + _PASSED
    unknown = [str(k) for k in data if k not in tables]
    if unknown:
        raise ValueError("spec " + unknown_keys_message("table", unknown, list(tables), ""))
    for table, values in data.items():
        if not isinstance(values, Mapping):
            raise ValueError(f"spec [{table}] must be a table, got {values!r}")
        if table in _PASSED:
            spec[table] = copy.deepcopy(dict(values))
            continue
        kinds = _KINDS[table]
        unknown = [str(k) for k in values if k not in kinds]
        if unknown:
            raise ValueError("spec " + unknown_keys_message("key", unknown, list(kinds), f" in [{table}]"))
        target = spec.setdefault(table, {})
        for key, value in values.items():
            target[key] = _check(value, kinds[key], f"{table}.{key}")
    for table, kinds in _KINDS.items():
        missing = [k for k in kinds if k not in spec.get(table, {})]
        if missing:  # only the built-in spec itself can miss one
            raise ValueError(f"spec [{table}] is missing {', '.join(missing)}")
    _check_consistency(spec)
    return spec


def _number(x: Any, field: str) -> float:
    if not isinstance(x, numbers.Real) or isinstance(x, bool) or not math.isfinite(x):
        raise ValueError(f"spec {field} must be a finite number, got {x!r}")
    return x


def _check(value: Any, kind: str, field: str) -> Any:
    """``value`` of key ``field`` checked as ``kind`` (see :data:`_KINDS`), normalized."""
    if kind in ("range", "int"):
        lo, hi = value if isinstance(value, list) and len(value) == 2 else (value, value)
        if isinstance(value, list) and len(value) != 2:
            raise ValueError(f"spec {field} must be a number or a range [lo, hi], got {value!r}")
        for x in (lo, hi):
            _number(x, field)
            if kind == "int" and not isinstance(x, int):
                raise ValueError(f"spec {field} must be an integer or a range of integers, got {value!r}")
            if x < 0:
                raise ValueError(f"spec {field} must be >= 0, got {value!r}")
        if not lo <= hi:
            raise ValueError(f"spec {field} must have lo <= hi, got {value!r}")
        return [lo, hi]
    if kind == "engines":
        names = [value] if isinstance(value, str) else value
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise ValueError(f"spec {field} must be an engine name or a list of them, got {value!r}")
        return list(names)
    if kind == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"spec {field} must be true or false, got {value!r}")
        return value
    if kind == "point":
        if not isinstance(value, list) or len(value) != 3:
            raise ValueError(f"spec {field} must be 3 numbers, got {value!r}")
        return [_number(x, field) for x in value]
    x = _number(value, field)
    if kind == "count" and (not isinstance(x, int) or x < 1):
        raise ValueError(f"spec {field} must be an integer >= 1, got {value!r}")
    if kind == "fraction" and not 0.0 <= x <= 1.0:
        raise ValueError(f"spec {field} must be in [0, 1], got {value!r}")
    if x < 0:
        raise ValueError(f"spec {field} must be >= 0, got {value!r}")
    return x


def _check_consistency(spec: Mapping[str, Any]) -> None:
    """The checks between keys."""
    scene = spec["scene"]
    if not all(a < b for a, b in zip(scene["region_min"], scene["region_max"])):
        raise ValueError(f"spec scene.region_min must be < scene.region_max on every axis, got "
                         f"{scene['region_min']} and {scene['region_max']}")
    if spec["campaign"]["duration"][0] <= 0.0:
        raise ValueError(f"spec campaign.duration must be > 0, got {spec['campaign']['duration']}")
    if spec["targets"]["count"][0] < 1:
        raise ValueError(f"spec targets.count must be >= 1, got {spec['targets']['count']}")
    for key in ("radius", "length", "half_extent"):
        if scene[key][0] <= 0.0:
            raise ValueError(f"spec scene.{key} must be > 0, got {scene[key]}")
