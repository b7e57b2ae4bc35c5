"""The navigation field ρ(q_v, q_r): the direction of the applied reference (DESIGN.md §3).

Evaluated at the applied reference ``q_v`` (a steady-state configuration, not the measured
state), ``ρ = ρ_att + ρ_q + ρ_rep + ρ_circ``:

- attraction ``ρ_att = (q_r − q_v) / max(‖q_r − q_v‖, η)``: unit norm far from the target,
  proportional within the smoothing radius η, so ``q_v`` lands on ``q_r`` without chattering;
- joint-range repulsion, per joint ``i``:
  ``max((ζ_q − (q_v,i − q_min,i)) / (ζ_q − δ_q), 0) − max((ζ_q − (q_max,i − q_v,i)) / (ζ_q − δ_q), 0)``;
- distance repulsion, for every robot–obstacle, robot–human and self pair ``j`` with signed
  distance ``d_j`` at ``q_v``: amplitude ``a_j = max((ζ_c − d_j) / (ζ_c − δ_c), 0)`` (ζ_c, δ_c of
  the pair's class: ``obstacles``, ``humans`` or ``self_collision``) along the normalized
  joint-space gradient ``ĝ_j = ∇_q d_j / ‖∇_q d_j‖`` (``J_pᵀ n``, and ``(J_a − J_b)ᵀ n`` for self
  pairs, as returned by ``robot.distances`` and ``robot.near_pairs``);
- circulation ``ρ_circ`` (see :func:`circulation`): the attraction's component tangent to every
  active constraint, scaled by ``navigation.circulation`` × the largest repulsion amplitude.

Why a circulation term.  Attraction and repulsion alone balance on a saddle when the target
lies straight behind an obstacle: the attraction points into it, the repulsion straight back.
Adding the attraction's tangential part, amplified where it is small, slides ``q_v`` off the
saddle along the obstacle's surface towards the target.  Being tangent to every active
constraint, it never brings ``q_v`` closer to any obstacle, human, other link or joint limit
within their influence margins, and it vanishes where the attraction does, so it creates no
equilibrium of its own.

Only the pairs within their influence margin (``d_j < ζ_c``) contribute; the work on them is
vectorized (no Python loop over pairs).  One evaluation makes one call into the Rust core,
``robot.near_pairs``, which returns just those pairs (class, distance, gradient) and the
smallest distance over all of them: no per-pair names, no scene look-up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._core import PAIR_CLASSES
from .config import Config

__all__ = [
    "NavigationField",
    "FieldValue",
    "attraction",
    "joint_range_repulsion",
    "distance_repulsion",
    "circulation",
]

# Gradients shorter than this (m/rad) belong to pairs that q cannot move (e.g. two shapes on
# the base); they get no direction rather than a unit vector made of rounding noise.
_GRADIENT_FLOOR = 1e-12
# Rank tolerance of the active-constraint projector, relative to the largest singular value:
# directions below it are left in, so |ĝ_j · ρ_circ| <= 1e-9 ‖ρ_circ‖ for every active pair j.
_RANK_TOL = 1e-9
# λ_min / λ_max of NᵀN above which N has full rank beyond doubt (see circulation()).
_FULL_RANK_CERTIFICATE = 1e-10
# Below this fraction of the attraction, the tangential part is no longer normalized but
# fades linearly to 0: full-strength circulation at a near-saddle (it is what escapes it),
# yet continuous, so q_v does not chatter where the tangential part vanishes (at an
# equilibrium on an obstacle's surface).
_TANGENT_FLOOR = 0.1

# The pair classes, in the order of their codes in ``robot.near_pairs`` (0, 1, 2): the
# core's definition.
CLASS_NAMES = PAIR_CLASSES


def attraction(q_v: np.ndarray, q_r: np.ndarray, eta: float) -> np.ndarray:
    """``ρ_att = (q_r − q_v) / max(‖q_r − q_v‖, η)``.

    Args:
        q_v: (nq,) applied reference, rad.
        q_r: (nq,) target, rad.
        eta: smoothing radius η > 0, rad.

    Returns:
        (nq,) attraction, norm ``min(‖q_r − q_v‖ / η, 1)``.
    """
    e = q_r - q_v
    return e / max(math.sqrt(e @ e), eta)


def joint_range_repulsion(q_v, q_min, q_max, zeta_q: float, delta_q: float) -> np.ndarray:
    """Per-joint push away from the joint limits within the influence margin ζ_q.

    Args:
        q_v: (nq,) applied reference, rad.
        q_min, q_max: (nq,) joint ranges, rad.
        zeta_q: influence margin, rad, > delta_q.
        delta_q: static safety margin, rad: the push is 1 at ``delta_q`` from a limit.

    Returns:
        (nq,) repulsion: > 0 near ``q_min``, < 0 near ``q_max``, 0 elsewhere.
    """
    low, high = q_v - q_min, q_max - q_v
    if low.min() >= zeta_q and high.min() >= zeta_q:  # no joint near a limit: the usual case
        return np.zeros(q_v.shape)
    scale = 1.0 / (zeta_q - delta_q)
    return scale * (np.maximum(zeta_q - low, 0.0) - np.maximum(zeta_q - high, 0.0))


def distance_repulsion(gradient: np.ndarray, distance: np.ndarray, zeta, delta):
    """Amplitudes and directions of the distance repulsion of P pairs.

    Args:
        gradient: (P, nq) joint-space gradients ``∇_q d`` of the signed distances, m/rad.
        distance: (P,) signed distances, m.
        zeta: influence margins, m, scalar or (P,).
        delta: safety margins, m, scalar or (P,), < zeta: the amplitude is 1 at ``delta``.

    Returns:
        (amplitude (P,) >= 0, direction (P, nq)): ``max((ζ − d) / (ζ − δ), 0)`` and
        ``∇_q d / ‖∇_q d‖`` (rows of 0 where the gradient vanishes).  The repulsion is
        ``amplitude @ direction``.
    """
    amplitude = np.maximum((zeta - distance) / (zeta - delta), 0.0)
    norm = np.sqrt(np.einsum("ij,ij->i", gradient, gradient))
    # 1 / inf = 0: no direction for the gradients below the floor, without a masked divide.
    norm[norm <= _GRADIENT_FLOOR] = np.inf
    return amplitude, gradient * np.divide(1.0, norm, out=norm)[:, None]


def circulation(rho_att: np.ndarray, normals: np.ndarray, amplitude: float, gain: float) -> np.ndarray:
    """The vortex term: the attraction's part tangent to every active constraint.

    With ``N`` the (m, nq) matrix whose rows are the constraints active at ``q_v`` — the
    unit gradients ``ĝ_j`` of the pairs within their influence margin and the unit vectors
    ``e_i`` of the joints within ``ζ_q`` of a limit — and ``P = I − N⁺N`` the orthogonal
    projector onto their common tangent space (the null space of ``N``)::

        t      = P ρ_att
        ρ_circ = gain · amplitude · ‖ρ_att‖ · t / max(‖t‖, 0.1 ‖ρ_att‖)

    Never points into an obstacle.  For every active pair ``j``, ``ĝ_j`` is a row of ``N``,
    so ``ĝ_j · t = (P ĝ_j) · ρ_att = 0`` (P is symmetric and annihilates the row space of N),
    hence ``∇_q d_j · ρ_circ = ‖∇_q d_j‖ · ĝ_j · ρ_circ = 0 >= 0``: to first order the
    circulation keeps every distance within its influence margin constant, and likewise
    leaves every joint near its limit alone.  (Singular directions of N below 1e-9 of the
    largest are not projected out, which bounds ``|ĝ_j · ρ_circ|`` by ``1e-9 ‖ρ_circ‖``.)
    Pairs outside their influence margin are not constrained, but they are at least ζ − δ
    from their safety margin, and they become active before they get there.

    No new equilibria.  ``ρ_circ`` is parallel to ``t``, the tangential part of ``ρ_att``,
    and ``ρ_rep`` is in the row space of N, so the tangential part of ρ vanishes iff ``t``
    does: where ``ρ = 0`` without circulation, ``ρ = 0`` with it, and conversely.  It also
    vanishes with the attraction, at the target.

    Args:
        rho_att: (nq,) attraction.
        normals: (m, nq) active constraint directions (unit rows); m may be 0.
        amplitude: the largest repulsion amplitude among the active pairs, >= 0.
        gain: ``navigation.circulation`` >= 0.

    Returns:
        (nq,) circulation; 0 when nothing is active.
    """
    scale = gain * amplitude
    att_norm = math.sqrt(rho_att @ rho_att)
    if normals.shape[0] == 0 or scale == 0.0 or att_norm == 0.0:
        return np.zeros(rho_att.shape)
    if normals.shape[0] >= rho_att.size:
        # With at least nq constraints N is usually of full rank: no tangent space is left.
        # The eigenvalues of NᵀN, N's squared singular values to within ~1e-14 of the
        # largest, show it at 2/3 of the cost of the singular values themselves (and 2/5
        # of the SVD's): λ_min > 1e-10 λ_max puts σ_min above ~1e-5 σ_max, far above the
        # rank tolerance, so the SVD below would find no tangent space either.
        lam = np.linalg.eigvalsh(normals.T @ normals)
        if lam[0] > _FULL_RANK_CERTIFICATE * lam[-1]:
            return np.zeros(rho_att.shape)
    _, sv, vt = np.linalg.svd(normals, full_matrices=False)
    row_space = vt[sv > _RANK_TOL * sv[0]]
    if row_space.shape[0] == rho_att.size:  # no tangent space left: t would be rounding noise
        return np.zeros(rho_att.shape)
    t = rho_att - row_space.T @ (row_space @ rho_att)
    return (scale * att_norm / max(math.sqrt(t @ t), _TANGENT_FLOOR * att_norm)) * t


@dataclass(frozen=True)
class FieldValue:
    """One evaluation of the navigation field; every vector is (nq,).

    Attributes:
        rho: the field ρ, the sum of the four parts below.
        attraction: ρ_att.
        joint_range: the joint-range repulsion.
        repulsion: the obstacle, human and self-collision repulsion.
        circulation: ρ_circ.
        active_pairs: number of pairs within their influence margin.
        min_distance: smallest signed distance over all pairs at q_v, m (inf if none).
    """

    rho: np.ndarray
    attraction: np.ndarray
    joint_range: np.ndarray
    repulsion: np.ndarray
    circulation: np.ndarray
    active_pairs: int
    min_distance: float


class NavigationField:
    """ρ(q_v, q_r) for one robot in one scene, with the configuration's parameters.

    Args:
        robot: an ``erg.Robot`` (its ``near_pairs`` gives the signed distances and
            gradients of the pairs within their influence margin).
        scene: an ``erg.Scene``, or None for free space (self-collisions still repel).
            Obstacles may move, be added or removed between evaluations.
        config: an ``erg.Config``; ``navigation`` gives η, ζ_q, δ_q and the circulation
            gain, ``obstacles`` / ``humans`` / ``self_collision`` each class's ζ and δ.
            Read once: later changes to it have no effect.
    """

    def __init__(self, robot: Any, scene: Any = None, config: Config | None = None):
        config = config if config is not None else Config()
        nav = config.navigation
        self.robot = robot
        self.scene = scene
        self.eta, self.zeta_q, self.delta_q = nav.eta, nav.zeta_q, nav.delta_q
        self.gain = nav.circulation
        self.q_min = np.asarray(robot.q_min, dtype=np.float64)
        self.q_max = np.asarray(robot.q_max, dtype=np.float64)
        tables = [getattr(config, name) for name in CLASS_NAMES]
        # Per class code (the ``cls`` of ``robot.near_pairs``): ζ and δ.
        self._zeta = np.array([t.zeta for t in tables])
        self._delta = np.array([t.delta for t in tables])
        self._eye = np.eye(robot.nq)

    def evaluate(self, q_v: np.ndarray, q_r: np.ndarray) -> FieldValue:
        """ρ at ``q_v`` towards ``q_r``.

        Args:
            q_v: (nq,) applied reference, rad (float64, finite: not checked here).
            q_r: (nq,) target, rad.

        Returns:
            The field and its parts.
        """
        att = attraction(q_v, q_r, self.eta)
        joint = joint_range_repulsion(q_v, self.q_min, self.q_max, self.zeta_q, self.delta_q)

        # Only the pairs within their influence margin, from the core.
        cls, distance, gradient, min_distance = self.robot.near_pairs(q_v, self.scene, self._zeta)
        active = distance.size
        if active:
            amplitude, direction = distance_repulsion(gradient, distance, self._zeta[cls], self._delta[cls])
            rep = amplitude @ direction
        else:
            rep = np.zeros(att.shape)

        if self.gain > 0.0 and active:
            # The joints within ζ_q of a limit are active constraints too.
            normals = np.concatenate((direction, self._eye[joint != 0.0])) if joint.any() else direction
            circ = circulation(att, normals, float(amplitude.max()), self.gain)
        else:
            circ = np.zeros(att.shape)

        return FieldValue(
            rho=att + joint + rep + circ,
            attraction=att,
            joint_range=joint,
            repulsion=rep,
            circulation=circ,
            active_pairs=active,
            min_distance=min_distance,
        )
