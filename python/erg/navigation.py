"""The navigation field ρ(q_v, q_r): the direction of the applied reference (docs/method.md §5).

Evaluated at the applied reference ``q_v`` (a steady-state configuration, not the measured
state), ``ρ = σ · (ρ_att + ρ_q + ρ_rep + ρ_circ)``:

- attraction ``ρ_att = (q_r − q_v) / max(‖q_r − q_v‖, η)``: unit norm far from the target,
  proportional within the smoothing radius η;
- joint-range repulsion, per joint ``i``:
  ``max((ζ_lo,i − (q_v,i − q_min,i)) / (ζ_lo,i − δ_q), 0) − max((ζ_hi,i − (q_max,i − q_v,i)) / (ζ_hi,i − δ_q), 0)``;
- distance repulsion, for every robot–obstacle, robot–human and self pair ``j`` with signed
  distance ``d_j`` at ``q_v``: amplitude ``a_j = max((ζ_j − d_j) / (ζ_j − δ_c), 0)`` (δ_c of
  the pair's class: ``obstacles``, ``humans`` or ``self_collision``) along the normalized
  joint-space gradient ``ĝ_j = ∇_q d_j / ‖∇_q d_j‖`` (``J_pᵀ n``, and ``(J_a − J_b)ᵀ n`` for self
  pairs, as returned by ``robot.near_pairs``);
- circulation ``ρ_circ`` (see :func:`circulation`): the attraction's component tangent to every
  active constraint, scaled by ``navigation.circulation`` × the largest repulsion amplitude;
- ``σ = max(‖e‖, η) / max(‖e‖∞, η)`` with ``e = q_r − q_v``, in [1, √nq]: a positive factor
  on the whole field, so that Δ is the speed of the joint that has the farthest to go (the
  joint-speed limits are per joint) whatever the direction; it changes no direction, no
  equilibrium and no sign of ``ρ · ĝ_j``.

Margins relative to the target.  With the class margins ζ_c (``zeta`` of the class, ``zeta_q``)
a target inside an influence margin is not an equilibrium: the repulsion at ``q_r`` is not zero
and ``q_v`` stops short of it.  With ``navigation.target_relative`` (the default) the margins
are taken from the target's own clearance when the target is set (:meth:`NavigationField.set_target`;
again whenever ``q_r`` or the scene's obstacle ids change):

- joint sides: ``ζ_lo,i = min(ζ_q, max(q_r,i − q_min,i, δ_q + ε))`` (and alike for the upper
  side), the class margin ζ_q on a side the target itself violates (closer than δ_q);
- pairs: ``ζ_j = min(ζ_c, max(d_j(q_r), δ_c + ε) + β ‖∇d_j(q_v)‖ max(‖q_r − q_v‖ − η, 0))``,
  with ``β = navigation.margin_growth``; the class margin ζ_c for pairs the target violates
  (``d_j(q_r) < δ_c``; such a person's pair is *held*: the target stays admissible, as they
  may walk off, but the governor does not land while it repels).  People's pairs are
  otherwise no exception: a person who stands by the target when it is set lets the arm
  reach it; one who comes closer afterwards is repelled from (the frozen margin is then
  above the pair's distance at ``q_r``).

So at the target every repulsion vanishes (``d_j(q_r) ≥ ζ_j``) and ``q_r`` is an equilibrium,
while the barrier stays at δ (the amplitude is 1 at ``d_j = δ_c`` whatever ζ_j).  The growth
term bounds how much closer than with the class margins a path may pass: pair ``j``'s margin
is reduced only where its distance could, to first order, still become the target's on the
way there (``β ‖∇d_j‖ ‖q_r − q_v‖`` is that first-order change for β = 1); far from the target
the class margins apply as before. Within η of the target, where the attraction weakens
in proportion, the margins stay the target's: an active pair is then one whose distance is
below the target's, and its repulsion points (to first order) towards the target too.  docs/method.md §5.5 ("Exact arrival") has the argument.

Why a circulation term.  Attraction and repulsion alone balance on a saddle when the target
lies straight behind an obstacle: the attraction points into it, the repulsion straight back.
Adding the attraction's tangential part, amplified where it is small, slides ``q_v`` off the
saddle along the obstacle's surface towards the target.  Being tangent to every active
constraint, it never brings ``q_v`` closer to any obstacle, human, other link or joint limit
within their influence margins, and it vanishes where the attraction does, so it creates no
equilibrium of its own.

One evaluation is one call into the Rust core (``erg._core.NavigationField.evaluate``): the
distances of every pair at ``q_v``, in the core's fixed pair order (which is how the pairs are
matched to their margins at the target), and the field computed on them without allocating.
The margins are computed here, in :meth:`NavigationField.set_target`, and handed to the core
once per target. The same field in numpy (``evaluate(..., reference=True)``, one
``robot.near_pairs`` call with unbounded margins, vectorized over the pairs) is the reference
the core is tested against, and what a robot that is not an ``erg._core.Robot`` gets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _core
from ._core import PAIR_CLASSES
from .config import Config

__all__ = [
    "NavigationField",
    "FieldValue",
    "attraction",
    "joint_range_repulsion",
    "distance_repulsion",
    "circulation",
    "speed_scale",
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
_HUMANS = PAIR_CLASSES.index("humans")
# Unbounded influence margins: ``near_pairs`` then returns every pair, in its fixed order.
_UNBOUNDED = np.full(3, np.inf)
# Smallest width of a target-relative barrier (m for pairs, rad for joint sides): a target
# within it of δ keeps a repulsion that rises from 0 to 1 over ε instead of a step.
_EPSILON = 1e-3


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


def joint_range_repulsion(q_v, q_min, q_max, zeta_q, delta_q: float, zeta_high=None) -> np.ndarray:
    """Per-joint push away from the joint limits within the influence margin.

    Args:
        q_v: (nq,) applied reference, rad.
        q_min, q_max: (nq,) joint ranges, rad.
        zeta_q: influence margin of the lower limits, rad, scalar or (nq,), > delta_q.
        delta_q: static safety margin, rad: the push is 1 at ``delta_q`` from a limit.
        zeta_high: influence margin of the upper limits, rad, scalar or (nq,); default
            ``zeta_q``.

    Returns:
        (nq,) repulsion: > 0 near ``q_min``, < 0 near ``q_max``, 0 elsewhere.
    """
    zeta_high = zeta_q if zeta_high is None else zeta_high
    low, high = q_v - q_min, q_max - q_v
    if (low >= zeta_q).all() and (high >= zeta_high).all():  # no joint near a limit: the usual case
        return np.zeros(q_v.shape)
    return np.maximum(zeta_q - low, 0.0) / (zeta_q - delta_q) - np.maximum(zeta_high - high, 0.0) / (zeta_high - delta_q)


def distance_repulsion(gradient: np.ndarray, distance: np.ndarray, zeta, delta, norm=None):
    """Amplitudes and directions of the distance repulsion of P pairs.

    Args:
        gradient: (P, nq) joint-space gradients ``∇_q d`` of the signed distances, m/rad.
        distance: (P,) signed distances, m.
        zeta: influence margins, m, scalar or (P,).
        delta: safety margins, m, scalar or (P,), < zeta: the amplitude is 1 at ``delta``.
        norm: (P,) the gradients' norms if already at hand (it is overwritten).

    Returns:
        (amplitude (P,) >= 0, direction (P, nq)): ``max((ζ − d) / (ζ − δ), 0)`` and
        ``∇_q d / ‖∇_q d‖`` (rows of 0 where the gradient vanishes).  The repulsion is
        ``amplitude @ direction``.
    """
    amplitude = np.maximum((zeta - distance) / (zeta - delta), 0.0)
    norm = np.sqrt(np.einsum("ij,ij->i", gradient, gradient)) if norm is None else norm.copy()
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


def speed_scale(e: np.ndarray, eta: float) -> float:
    """``σ = max(‖e‖, η) / max(‖e‖∞, η)``: the factor that makes Δ the speed of the joint
    with the farthest to go (1 for a one-joint move, up to √nq for an all-joint one)."""
    return max(math.sqrt(e @ e), eta) / max(float(np.abs(e).max(initial=0.0)), eta)


@dataclass(frozen=True)
class FieldValue:
    """One evaluation of the navigation field; every vector is (nq,).

    Attributes:
        rho: the field ρ = scale × (the sum of the four parts below).
        attraction: ρ_att.
        joint_range: the joint-range repulsion.
        repulsion: the obstacle, human and self-collision repulsion.
        circulation: ρ_circ.
        scale: σ, the speed factor (see :func:`speed_scale`).
        held: the part of ``repulsion`` whose margins are not relative to the target (the
            pairs the target violates; every pair's without ``navigation.target_relative``):
            what is left of the field at the target itself.
        active_pairs: number of pairs within their influence margin.
        min_distance: smallest signed distance over all pairs at q_v, m (inf if none).
    """

    rho: np.ndarray
    attraction: np.ndarray
    joint_range: np.ndarray
    repulsion: np.ndarray
    circulation: np.ndarray
    scale: float
    held: np.ndarray
    active_pairs: int
    min_distance: float


class NavigationField:
    """ρ(q_v, q_r) for one robot in one scene, with the configuration's parameters.

    Args:
        robot: an ``erg.Robot`` (its ``near_pairs`` gives the signed distances and
            gradients of the pairs).
        scene: an ``erg.Scene``, or None for free space (self-collisions still repel).
            Obstacles may move, be added or removed between evaluations.
        config: an ``erg.Config``; ``navigation`` gives η, ζ_q, δ_q, the circulation gain
            and the target-relative margins, ``obstacles`` / ``humans`` /
            ``self_collision`` each class's ζ and δ. Read once: later changes to it have
            no effect.

    Attributes:
        target_admissible: whether the target (as of :meth:`set_target`) is at least δ from
            every joint limit and every obstacle and self pair (people aside: a person on
            the target when it is set may walk off; their pair is held meanwhile).
    """

    def __init__(self, robot: Any, scene: Any = None, config: Config | None = None):
        config = config if config is not None else Config()
        nav = config.navigation
        self.robot = robot
        self.scene = scene
        self.eta, self.zeta_q, self.delta_q = nav.eta, nav.zeta_q, nav.delta_q
        self.gain = nav.circulation
        self.relative, self.growth = nav.target_relative, nav.margin_growth
        self.q_min = np.asarray(robot.q_min, dtype=np.float64)
        self.q_max = np.asarray(robot.q_max, dtype=np.float64)
        tables = [getattr(config, name) for name in CLASS_NAMES]
        # Per class code (the ``cls`` of ``robot.near_pairs``): ζ and δ.
        self._zeta = np.array([t.zeta for t in tables])
        self._delta = np.array([t.delta for t in tables])
        self._eye = np.eye(robot.nq)
        # The per-tick evaluation in the core; None for a stand-in robot (tests), which
        # gets the reference.
        self._core = (_core.NavigationField(robot, self.eta, self.delta_q, self.gain, self.growth)
                      if isinstance(robot, _core.Robot) else None)
        self._target: np.ndarray | None = None
        self._layout: int | None = None
        self.target_admissible = False

    # -- the margins at the target ------------------------------------------------------

    def _scene_layout(self) -> int | None:
        # The layout stamp, not the ids: reading it allocates nothing.
        return None if self.scene is None else self.scene.layout_stamp

    def set_target(self, q_r: np.ndarray) -> None:
        """Take the margins from the target's clearance (one ``near_pairs`` call at q_r).

        :meth:`evaluate` calls it itself when ``q_r`` or the scene's obstacle ids have
        changed since; between those, the margins stay frozen (an obstacle approaching a
        parked arm must still push it away).

        Args:
            q_r: (nq,) target, rad (float64, finite: not checked here).
        """
        cls, distance, _, _ = self.robot.near_pairs(q_r, self.scene, _UNBOUNDED)
        zeta_c, delta_c = self._zeta[cls], self._delta[cls]
        clear = distance >= delta_c
        relative = clear & self.relative
        # max(d, δ + ε) then min(ζ_c, ·): a pair the target touches still has a barrier of
        # width ε; one beyond ζ_c is the class's.
        self._pair_zeta = np.where(relative, np.minimum(zeta_c, np.maximum(distance, delta_c + _EPSILON)), zeta_c)
        self._pair_zeta_class = zeta_c
        self._pair_delta = delta_c
        self._pair_grows = relative & (self._pair_zeta < zeta_c)
        self._pair_held = ~relative
        low, high = q_r - self.q_min, self.q_max - q_r
        zq, dq = self.zeta_q, self.delta_q
        self._zeta_low = np.where((low >= dq) & self.relative, np.minimum(zq, np.maximum(low, dq + _EPSILON)), zq)
        self._zeta_high = np.where((high >= dq) & self.relative, np.minimum(zq, np.maximum(high, dq + _EPSILON)), zq)
        target, layout = np.array(q_r, dtype=np.float64), self._scene_layout()
        if self._core is not None:  # first: margins it refuses are not recorded as taken
            self._core.set_margins(target, layout, self._pair_zeta, zeta_c, delta_c,
                                   self._pair_grows, self._pair_held, self._zeta_low, self._zeta_high)
        # People aside: one standing on the target when it is set may walk off; their pair
        # is held meanwhile, and the governor does not land while it repels.
        self.target_admissible = bool(clear[cls != _HUMANS].all() and (low >= dq).all() and (high >= dq).all())
        self._target, self._layout = target, layout

    # -- the field -----------------------------------------------------------------------

    def evaluate(self, q_v: np.ndarray, q_r: np.ndarray, *, reference: bool = False) -> FieldValue:
        """ρ at ``q_v`` towards ``q_r``.

        Args:
            q_v: (nq,) applied reference, rad (float64, finite: not checked here).
            q_r: (nq,) target, rad.
            reference: compute it in numpy instead of the core (the same field, to
                within rounding: the core is tested against it).

        Returns:
            The field and its parts.
        """
        if self._core is None or reference:
            return self._evaluate_reference(q_v, q_r)
        return FieldValue(*self.with_margins(lambda: self._core.evaluate(q_v, q_r, self.scene), q_r))

    def with_margins(self, call, q_r: np.ndarray):
        """``call()``, a call into the core's field that returns None when its margins are
        not the ones at ``q_r`` (a new target, or the scene's layout or pairs changed):
        then again after :meth:`set_target`.

        Args:
            call: no arguments; returns None or what the caller wants.
            q_r: (nq,) target, rad.

        Returns:
            What ``call()`` returned with the margins current.
        """
        value = call()
        if value is None:
            self.set_target(q_r)
            value = call()
            if value is None:
                raise ValueError("the scene's pairs changed while the field was evaluated")
        return value

    def _evaluate_reference(self, q_v: np.ndarray, q_r: np.ndarray) -> FieldValue:
        if self._target is None or (q_r != self._target).any() or self._layout != self._scene_layout():
            self.set_target(q_r)
        e = q_r - q_v
        att = attraction(q_v, q_r, self.eta)
        joint = joint_range_repulsion(q_v, self.q_min, self.q_max, self._zeta_low, self.delta_q, self._zeta_high)

        cls, distance, gradient, min_distance = self.robot.near_pairs(q_v, self.scene, _UNBOUNDED)
        if distance.size != self._pair_zeta.size:  # pairs added or removed in place
            self.set_target(q_r)
        # The class margin bounds every pair's margin: only those pairs can be active.
        near = np.flatnonzero(distance < self._pair_zeta_class)
        active = 0
        rep, held = np.zeros(att.shape), np.zeros(att.shape)
        if near.size:
            zeta = self._pair_zeta[near]
            norm = np.sqrt(np.einsum("ij,ij->i", gradient[near], gradient[near]))
            if self.growth > 0.0:
                grow = self._pair_grows[near]
                if grow.any():
                    # From η on: within it the attraction is proportional, and frozen margins
                    # keep every active repulsion pointing towards q_r (see the module doc).
                    reach = self.growth * max(math.sqrt(e @ e) - self.eta, 0.0)
                    zeta = np.where(grow, np.minimum(self._pair_zeta_class[near], zeta + reach * norm), zeta)
            amplitude, direction = distance_repulsion(gradient[near], distance[near], zeta, self._pair_delta[near], norm)
            on = amplitude > 0.0
            active = int(on.sum())
            if active:
                amplitude, direction = amplitude[on], direction[on]
                rep = amplitude @ direction
                held_rows = self._pair_held[near][on]
                if held_rows.any():
                    held = amplitude[held_rows] @ direction[held_rows]

        if self.gain > 0.0 and active:
            # The joints within their margin of a limit are active constraints too.
            normals = np.concatenate((direction, self._eye[joint != 0.0])) if joint.any() else direction
            circ = circulation(att, normals, float(amplitude.max()), self.gain)
        else:
            circ = np.zeros(att.shape)

        scale = speed_scale(e, self.eta)
        return FieldValue(
            rho=scale * (att + joint + rep + circ),
            attraction=att,
            joint_range=joint,
            repulsion=rep,
            circulation=circ,
            scale=scale,
            held=held,
            active_pairs=active,
            min_distance=min_distance,
        )
