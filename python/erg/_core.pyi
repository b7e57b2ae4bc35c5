"""Type stubs of ``erg._core``, the PyO3 bindings over the Rust core (``rust/erg-py``).

Arrays are float64 numpy arrays. Anything array-like is accepted and copied in before
the call computes (views, read-only, misaligned and byte-swapped buffers included; the
caller's memory is never read once the GIL is released); results are new arrays. Units
are SI, angles in radians, world frame z up. Bad input raises ``ValueError``
(``TypeError`` for an argument of the wrong type, ``FileNotFoundError`` for missing
files).

Threads: Robot, Scene and Dsm may be used from several threads at once; no call is
refused for being busy. A Robot gives each concurrent call a workspace of its own; a
Scene applies each call atomically under a lock held well under a microsecond; every
computation reads a copy of the scene taken when it starts.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

_Array = npt.NDArray[np.float64]
_ArrayLike = npt.ArrayLike
_Path = str | os.PathLike[str]

__version__: str

PAIR_CLASSES: tuple[str, str, str]
"""The pair classes' names indexed by their codes: ``("obstacles", "humans",
"self_collision")`` (``Robot.distances()["kind"]``, the ``cls`` of ``near_pairs``)."""

def _allocation_count() -> int:
    """Heap allocations made by the Rust side so far, all threads (for tests)."""

class Robot:
    """A robot arm: fixed kinematic and inertial model, its geometry, and a pool of
    workspaces (one per concurrent call)."""

    @staticmethod
    def from_urdf(
        path: _Path,
        locked_joints: Mapping[str, float] | None = None,
        ee_frame: str | None = None,
        srdf: _Path | None = None,
        package_dirs: Sequence[_Path] | None = None,
    ) -> Robot: ...
    @property
    def nq(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def frame_names(self) -> list[str]: ...
    @property
    def ee_frame(self) -> str: ...
    @property
    def q_min(self) -> _Array:
        """(nq,) rad or m."""
    @property
    def q_max(self) -> _Array:
        """(nq,) rad or m."""
    @property
    def dq_max(self) -> _Array:
        """(nq,) rad/s or m/s."""
    @property
    def tau_max(self) -> _Array:
        """(nq,) N·m or N."""
    @property
    def tau_min(self) -> _Array:
        """(nq,) ``-tau_max``."""
    @property
    def mass(self) -> float:
        """Total moving mass, kg."""
    @property
    def srdf(self) -> str | None: ...
    def gravity(self, q: _ArrayLike) -> _Array:
        """g(q), (nq,)."""
    def rnea(self, q: _ArrayLike, dq: _ArrayLike, ddq: _ArrayLike) -> _Array:
        """M q̈ + C q̇ + g, (nq,)."""
    def nonlinear_effects(self, q: _ArrayLike, dq: _ArrayLike) -> _Array:
        """C q̇ + g, (nq,)."""
    def mass_matrix(self, q: _ArrayLike) -> _Array:
        """M(q), (nq, nq) full symmetric."""
    def forward_dynamics(self, q: _ArrayLike, dq: _ArrayLike, tau: _ArrayLike) -> _Array:
        """q̈, (nq,)."""
    def frame_placement(self, q: _ArrayLike, frame: str | None = None) -> _Array:
        """(4, 4) world pose of a link frame (default: the end-effector)."""
    def frame_jacobian(self, q: _ArrayLike, frame: str | None = None) -> _Array:
        """(6, nq), world-aligned axes at the frame origin, rows [v; ω]."""
    def with_payload(self, mass: float, com: _ArrayLike, inertia: _ArrayLike | None = None) -> Robot:
        """A new Robot with a rigid payload on the end-effector link."""
    def distances(self, q: _ArrayLike, scene: Scene | None = None) -> dict[str, Any]:
        """Every robot–obstacle and self pair: ``kind`` (the class code, an index in
        ``PAIR_CLASSES``), ``shape``, ``link``, ``other``, ``distance`` (P,),
        ``point_robot``, ``point_other``, ``normal`` (P, 3), ``gradient`` (P, nq)."""
    def near_pairs(
        self, q: _ArrayLike, scene: Scene | None, zeta: _ArrayLike
    ) -> tuple[npt.NDArray[np.int64], _Array, _Array, float]:
        """The pairs closer than their class's influence margin ``zeta`` (3,: obstacles,
        humans, self), for the navigation field: ``(cls, distance, gradient,
        min_distance)``, class codes (m,) (``PAIR_CLASSES``: 0 obstacles, 1 humans, 2 self), signed
        distances (m,), gradients (m, nq), and the smallest distance over all pairs."""
    def min_distance(self, q: _ArrayLike, scene: Scene) -> float: ...
    def min_self_distance(self, q: _ArrayLike) -> float: ...
    @property
    def shape_names(self) -> list[str]: ...
    @property
    def shape_links(self) -> list[str]: ...
    @property
    def shapes(self) -> list[dict[str, Any]]: ...
    @property
    def self_pairs(self) -> list[tuple[int, int]]: ...

class Scene:
    """Obstacles in the world frame with stable integer ids; every method may be called
    from any thread, each call applied atomically."""

    def __init__(self) -> None: ...
    def copy(self) -> Scene:
        """An independent copy (same ids)."""
    def copy_from(self, source: Scene) -> None:
        """Makes this scene a copy of ``source`` in place (no allocation unless obstacles
        were added or removed since the last copy)."""
    def add_wall(self, normal: _ArrayLike, offset: float, *, speed: float = 0.0, exempt: Sequence[str] | None = None) -> int:
        """A half-space; forbidden side ``normal·p > offset``."""
    def add_sphere(self, center: _ArrayLike, radius: float, *, speed: float = 0.0, exempt: Sequence[str] | None = None) -> int: ...
    def add_cylinder(self, p0: _ArrayLike, p1: _ArrayLike, radius: float, *, speed: float = 0.0, exempt: Sequence[str] | None = None) -> int:
        """A finite cylinder with flat caps, axis from p0 to p1."""
    def add_capsule(self, p0: _ArrayLike, p1: _ArrayLike, radius: float, *, speed: float = 0.0, exempt: Sequence[str] | None = None) -> int: ...
    def add_box(self, pose: _ArrayLike, half_extents: _ArrayLike, *, speed: float = 0.0, exempt: Sequence[str] | None = None) -> int: ...
    def update(
        self,
        id: int,
        *,
        normal: _ArrayLike | None = None,
        offset: float | None = None,
        center: _ArrayLike | None = None,
        radius: float | None = None,
        p0: _ArrayLike | None = None,
        p1: _ArrayLike | None = None,
        pose: _ArrayLike | None = None,
        half_extents: _ArrayLike | None = None,
        speed: float | None = None,
    ) -> None:
        """Moves or resizes an obstacle in place."""
    def remove(self, id: int) -> None: ...
    def add_human(self, human: Any, *, speed: float = 0.0, exempt: Sequence[str] | None = None) -> int:
        """An ``erg.Human`` as one body of spheres and capsules in the human class."""
    def update_human(self, id: int, keypoints: _ArrayLike) -> None:
        """Moves a person to new key points (K, 3), in place; bad key points keep the pose."""
    @property
    def human_ids(self) -> list[int]: ...
    def human_shapes(self, id: int) -> list[int]: ...
    def bind(self, robot: Robot) -> None: ...
    @property
    def layout_stamp(self) -> int: ...
    @property
    def ids(self) -> list[int]: ...
    def obstacles(self) -> list[dict[str, Any]]: ...
    def __len__(self) -> int: ...
    def __contains__(self, id: object) -> bool: ...

class Dsm:
    """The dynamic safety margin (``erg.DynamicSafetyMargin`` wraps it)."""

    def __init__(self, robot: Robot, scene: Scene | None, settings: Mapping[str, Any]) -> None: ...
    def evaluate(self, q: _ArrayLike, dq: _ArrayLike, q_v: _ArrayLike, record: bool = False) -> dict[str, Any]:
        """Δ and its details; releases the GIL. Reads a copy of the scene taken when it
        starts; concurrent evaluations of one Dsm run one after the other."""
    def evaluate_with_field(
        self, field: NavigationField, q: _ArrayLike, dq: _ArrayLike, q_v: _ArrayLike, q_r: _ArrayLike
    ) -> tuple[tuple[_Array, _Array, _Array, _Array, _Array, float, _Array, int, float], dict[str, Any], _Array] | None:
        """``field.evaluate(q_v, q_r, scene)`` on this Dsm's scene and ``evaluate(q, dq,
        q_v)`` in one call, the GIL released once, the distances at ``q_v`` shared:
        ``(the field's tuple, the report, g(q))``, or None (nothing evaluated) when the
        field's margins are not current."""
    def trajectory(self) -> tuple[_Array, _Array, _Array, _Array]:
        """The last recorded prediction: t (N+1,), q, dq, tau (N+1, nq)."""
    @property
    def lever(self) -> _Array:
        """(nq,) lever arms r_j bounding robot-point speeds, m/rad."""

class NavigationField:
    """The navigation field's per-tick evaluation (``erg.NavigationField`` wraps it): the
    margins frozen at the target, then one distance evaluation and the field per call."""

    def __init__(self, robot: Robot, eta: float, delta_q: float, circulation: float, margin_growth: float) -> None: ...
    def set_margins(
        self,
        q_r: _ArrayLike,
        layout: int | None,
        zeta: _ArrayLike,
        zeta_class: _ArrayLike,
        delta: _ArrayLike,
        grows: _ArrayLike,
        held: _ArrayLike,
        zeta_low: _ArrayLike,
        zeta_high: _ArrayLike,
    ) -> None:
        """The margins taken at ``q_r`` in a scene of layout stamp ``layout``: per pair
        (P,), in the core's pair order, ζ_j, the class's ζ_c and δ_c, whether ζ_j grows
        and whether the pair is held; per joint (nq,), ζ of the lower and upper sides."""
    def evaluate(
        self, q_v: _ArrayLike, q_r: _ArrayLike, scene: Scene | None
    ) -> tuple[_Array, _Array, _Array, _Array, _Array, float, _Array, int, float] | None:
        """``(rho, attraction, joint_range, repulsion, circulation, scale, held,
        active_pairs, min_distance)`` (``erg.navigation.FieldValue``'s fields, in order),
        or None when the margins are not for this ``q_r``, scene layout or pair count;
        releases the GIL while it computes."""

class Planner:
    """Joint-space paths with clearance (``erg.planner.PathPlanner`` wraps it)."""

    def __init__(self, robot: Robot, scene: Scene | None = None) -> None: ...
    def plan(
        self,
        q_start: _ArrayLike,
        q_goal: _ArrayLike,
        *,
        delta: tuple[float, float, float] = (0.01, 0.05, 0.005),
        delta_q: float = 0.05,
        clearance: float = 0.03,
        step: float = 0.5,
        time_budget: float = 1.0,
        max_samples: int = 20000,
        shortcut_attempts: int = 200,
        seed: int = 0,
    ) -> dict[str, Any]:
        """RRT-Connect and shortcutting on a copy of the scene; releases the GIL. Keys:
        status, path (k, nq), clearance (k,), samples, nodes, checks, time."""
