"""Independent pure-Python reference of the dynamic safety margin (docs/method.md §7).

This is the oracle the Rust implementation (``erg._core``) is tested against, and the Python
speed baseline it is compared with. It uses only numpy, Pinocchio (dynamics, kinematics) and
coal (distances), and is written directly from the definition in docs/method.md §7 — nothing here
imports erg.

Robot geometry
--------------
``panda_collision.urdf`` describes every collision body as a cylinder plus a sphere of the same
radius at each end of its axis, i.e. a capsule (the union is exactly the capsule: a capsule is
the Minkowski sum of a segment and a ball = cylinder ∪ two end balls). Pinocchio loads each
primitive as its own ``GeometryObject`` (named ``<link>_<i>`` in URDF order). ``robot_shapes``
groups them back into capsules:

1. group geometry objects by (parent joint of the reduced model, URDF link = name of the parent
   frame); after locking the fingers, panda_link7, panda_hand and both fingers share joint 7
   but remain distinct groups because their URDF links differ;
2. inside a group, every cylinder is the core of one capsule; each sphere is assigned to the
   cylinder whose axis end point (cylinder placement · (0, 0, ±length/2)) it sits on (within
   1 mm — the URDF's rpy="1.57 …" rounding moves the ends by ~6e-5 m) and whose radius it has.
   Every cylinder must get exactly two spheres and every sphere one cylinder (asserted).
   ``RobotShape.p0/p1`` are the sphere centres (the capsule's segment); ``misalignment`` is how
   far the cylinder's ends are from them (6.4e-5 m for panda_hand, 3.9e-6 m for panda_link7[1],
   0 elsewhere): for those two the union differs from the ideal capsule by that much.

That gives 13 capsules for the Panda: link0..link4, link6 one each, link5 two, link7 two,
hand, left finger, right finger one each. A capsule is named ``<link>`` when its link has one
capsule, ``<link>[i]`` (i = 0, 1 in URDF order) otherwise.

The distance from a capsule to anything is the minimum over its three coal pieces. Where the
shapes are apart this is exact for the union; where they penetrate, it is -max(piece depth),
which for a convex obstacle can be less deep than the capsule's true penetration depth (never
matters for Δ, which is 0 as soon as any distance is below δ ≥ 0).

Conventions verified numerically in ``test_reference_dsm.py``
-------------------------------------------------------------
- ``coal.Halfspace(n, d)`` is the solid {x : n·x ≤ d}; a wall whose forbidden side is
  n·p > d is therefore ``coal.Halfspace(-n, -d)`` (the solid n·p ≥ d).
- ``coal.Capsule(radius, length)`` and ``coal.Cylinder(radius, length)``: ``length`` is the
  FULL length of the axis segment (``halfLength == length / 2``); both are centred at their
  local origin with the axis along local z.
- ``coal.Box(sx, sy, sz)`` takes full side lengths (``halfSide == side / 2``).
- ``coal.distance`` with ``DistanceRequest.enable_signed_distance = True`` returns the signed
  distance (negative = penetration depth).
- coal 3.0.3 bug: its analytic sphere–cylinder signed distance is wrong (too deep) when the
  sphere centre is inside the cylinder nearer a flat cap than the side;
  ``ReferenceDSM.signed_distance`` replaces that case by its closed form
  (``_fix_sphere_cylinder_penetration``).

Self-collision pairs
--------------------
Capsules on different rigid bodies (= joints of the reduced model), excluding parent–child
bodies and pairs whose URDF links appear in the SRDF's ``<disable_collisions>``. For the Panda
this leaves 28 capsule pairs (see ``self_collision_pairs``)::

    panda_link0, panda_link1, panda_link2  ×  panda_link5[0], panda_link5[1], panda_link6,
                                              panda_link7[0], panda_link7[1], panda_hand,
                                              panda_leftfinger, panda_rightfinger
    panda_link5[0], panda_link5[1]         ×  panda_leftfinger, panda_rightfinger
"""

from __future__ import annotations

import functools
import importlib.metadata
import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import coal
import numpy as np
import pinocchio as pin

EE_FRAME = "panda_hand_tcp"
LOCKED_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
CLASS_NAMES = (
    "torque",
    "joint_position",
    "joint_speed",
    "ee_linear_speed",
    "ee_angular_speed",
    "obstacles",
    "humans",
    "self_collision",
    "terminal",
)


# --------------------------------------------------------------------------------------------
# Robot model
# --------------------------------------------------------------------------------------------

def panda_paths():
    """(urdf, srdf, package_dir) of the Panda shipped by the example-robot-data wheel."""
    dist = importlib.metadata.distribution("example-robot-data")
    share = Path(dist.locate_file("cmeel.prefix/share"))
    base = share / "example-robot-data" / "robots" / "panda_description"
    urdf = base / "urdf" / "panda_collision.urdf"
    srdf = base / "srdf" / "panda.srdf"
    if not urdf.is_file() or not srdf.is_file():
        raise FileNotFoundError(f"Panda description not found under {base}")
    return str(urdf), str(srdf), str(share)


def panda_model():
    """Pinocchio model and collision geometry model of the Panda, fingers locked at 0.0.

    Returns ``(model, geom_model, ee_frame_id)``; ``ee_frame_id`` is the frame "panda_hand_tcp".
    """
    urdf, _, package_dir = panda_paths()
    full = pin.buildModelFromUrdf(urdf)
    geom_full = pin.buildGeomFromUrdf(full, urdf, pin.COLLISION, package_dirs=[package_dir])
    q_ref = pin.neutral(full)
    lock = []
    for name in LOCKED_JOINTS:
        jid = full.getJointId(name)
        q_ref[full.joints[jid].idx_q] = 0.0
        lock.append(jid)
    model, geom_model = pin.buildReducedModel(full, geom_full, lock, q_ref)
    ee = model.getFrameId(EE_FRAME)
    if ee >= len(model.frames):
        raise ValueError(f"frame {EE_FRAME!r} not in the model")
    return model, geom_model, ee


# --------------------------------------------------------------------------------------------
# Robot shapes (capsules as unions of coal pieces) and self-collision pairs
# --------------------------------------------------------------------------------------------

@dataclass
class RobotShape:
    """One robot capsule: the union of a coal cylinder and its two end spheres."""

    name: str                # "<link>" or "<link>[i]"
    link: str                # URDF link (what obstacles' "exempt" lists refer to)
    joint: int               # parent joint in the reduced model (= rigid body)
    radius: float
    p0: np.ndarray           # axis end points in the parent-joint frame
    p1: np.ndarray
    pieces: tuple            # indices into geom_model.geometryObjects (cylinder, sphere, sphere)
    misalignment: float = 0.0  # max distance between a cylinder end and its sphere centre


def robot_shapes(model, geom_model, tol=1e-3):
    """Group the geometry objects into capsules (see the module docstring for the rule)."""
    groups = {}
    for gid, go in enumerate(geom_model.geometryObjects):
        key = (int(go.parentJoint), model.frames[go.parentFrame].name)
        groups.setdefault(key, []).append(gid)

    shapes = []
    for (joint, link), gids in groups.items():
        cylinders = [g for g in gids
                     if isinstance(geom_model.geometryObjects[g].geometry, coal.Cylinder)]
        spheres = [g for g in gids
                   if isinstance(geom_model.geometryObjects[g].geometry, coal.Sphere)]
        if len(cylinders) + len(spheres) != len(gids):
            raise ValueError(f"link {link}: collision geometry other than cylinder/sphere")
        used = set()
        found = []
        for c in cylinders:
            go = geom_model.geometryObjects[c]
            r, h = go.geometry.radius, go.geometry.halfLength
            ends = [go.placement.act(np.array([0.0, 0.0, s * h])) for s in (-1.0, 1.0)]
            matched = []
            for end in ends:
                cand = [s for s in spheres if s not in used
                        and abs(geom_model.geometryObjects[s].geometry.radius - r) < 1e-9
                        and np.linalg.norm(
                            geom_model.geometryObjects[s].placement.translation - end) < tol]
                if len(cand) != 1:
                    raise ValueError(f"link {link}: cylinder {go.name} has no unique end sphere")
                used.add(cand[0])
                matched.append(cand[0])
            centres = [geom_model.geometryObjects[s].placement.translation.copy()
                       for s in matched]
            mis = max(np.linalg.norm(e - c_) for e, c_ in zip(ends, centres))
            found.append((c, matched, r, *centres, mis))
        if used != set(spheres):
            raise ValueError(f"link {link}: spheres not attached to any cylinder")
        for i, (c, matched, r, p0, p1, mis) in enumerate(found):
            name = link if len(found) == 1 else f"{link}[{i}]"
            shapes.append(RobotShape(name, link, joint, float(r), p0, p1, (c, *matched),
                                     float(mis)))
    return shapes


def srdf_disabled_pairs(srdf_path):
    """Set of frozenset({link1, link2}) from the SRDF's <disable_collisions> elements."""
    root = ET.parse(srdf_path).getroot()
    return {frozenset((e.get("link1"), e.get("link2"))) for e in root.iter("disable_collisions")}


def self_collision_pairs(model, shapes, srdf_path=None):
    """Index pairs (a, b), a < b, of capsules checked for self-collision.

    Kept: capsules on different rigid bodies (reduced-model joints), not parent–child bodies,
    and whose URDF links are not disabled in the SRDF.
    """
    disabled = srdf_disabled_pairs(srdf_path) if srdf_path else set()
    pairs = []
    for a in range(len(shapes)):
        for b in range(a + 1, len(shapes)):
            ja, jb = shapes[a].joint, shapes[b].joint
            if ja == jb:
                continue
            if model.parents[ja] == jb or model.parents[jb] == ja:
                continue
            if frozenset((shapes[a].link, shapes[b].link)) in disabled:
                continue
            pairs.append((a, b))
    return pairs


# --------------------------------------------------------------------------------------------
# Obstacles as coal shapes
# --------------------------------------------------------------------------------------------

def _frame_z_along(axis):
    """Rotation matrix whose third column is the unit vector ``axis``."""
    z = np.asarray(axis, dtype=float)
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def obstacle_to_coal(ob):
    """(coal shape, coal.Transform3s) of an obstacle dict (format of ``erg.benchmark``)."""
    kind = ob["kind"]
    if kind == "wall":
        n = np.asarray(ob["normal"], dtype=float)
        norm = np.linalg.norm(n)
        n, d = n / norm, float(ob["offset"]) / norm
        # forbidden side n·p > d  <=>  solid {n·p >= d} = {(-n)·p <= -d} = coal.Halfspace(-n, -d)
        return coal.Halfspace(-n, -d), coal.Transform3s()
    if kind == "sphere":
        return (coal.Sphere(float(ob["radius"])),
                coal.Transform3s(np.eye(3), np.asarray(ob["center"], dtype=float)))
    if kind in ("cylinder", "capsule"):
        p0 = np.asarray(ob["p0"], dtype=float)
        p1 = np.asarray(ob["p1"], dtype=float)
        length = float(np.linalg.norm(p1 - p0))
        r = float(ob["radius"])
        # coal's second argument is the FULL axis length (halfLength = length / 2)
        shape = coal.Cylinder(r, length) if kind == "cylinder" else coal.Capsule(r, length)
        rot = _frame_z_along(p1 - p0) if length > 0 else np.eye(3)
        return shape, coal.Transform3s(rot, 0.5 * (p0 + p1))
    if kind == "box":
        pose = np.asarray(ob["pose"], dtype=float)
        he = np.asarray(ob["half_extents"], dtype=float)
        return coal.Box(*(2.0 * he)), coal.Transform3s(pose[:3, :3], pose[:3, 3])
    raise ValueError(f"unknown obstacle kind {kind!r}")


def _fix_sphere_cylinder_penetration(shape1, tf1, shape2, tf2, d):
    """coal 3.0.3's analytic sphere–cylinder signed distance is wrong when the sphere CENTRE is
    inside the cylinder and nearer a flat cap than the curved side: it returns the depth of the
    exit through the side, −(R − ρ + r), instead of −(h − |z| + r) (verified: all wrong cases
    have the centre inside; centre-outside penetrations are exact). For a centre inside, the
    minimal exit is through the nearest face, so the exact value is −(min(h − |z|, R − ρ) + r).
    """
    t1, t2 = type(shape1), type(shape2)
    if t1 is coal.Sphere and t2 is coal.Cylinder:
        sph, tf_s, cyl, tf_c = shape1, tf1, shape2, tf2
    elif t1 is coal.Cylinder and t2 is coal.Sphere:
        sph, tf_s, cyl, tf_c = shape2, tf2, shape1, tf1
    else:
        return d
    local = tf_c.getRotation().T @ (tf_s.getTranslation() - tf_c.getTranslation())
    z, rho = abs(local[2]), math.hypot(local[0], local[1])
    if z <= cyl.halfLength and rho <= cyl.radius:
        return -(min(cyl.halfLength - z, cyl.radius - rho) + sph.radius)
    return d


def make_distance_request():
    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    # GJK's tolerance bounds the distance error on curved shapes: at 1e-9 a capsule–cylinder
    # distance came out 2.6e-10 m long (checked against a brute-force segment–cylinder
    # minimisation); at 1e-12 it is within 1e-12 m. Tighter, GJK sometimes fails outright
    # (returns -DBL_MAX), and EPA fails already at 1e-13.
    req.gjk_tolerance = 1e-12
    req.epa_tolerance = 1e-9
    return req


# --------------------------------------------------------------------------------------------
# Configuration access (erg.Config, SimpleNamespace or nested dicts)
# --------------------------------------------------------------------------------------------

def _get(obj, key):
    return obj[key] if isinstance(obj, Mapping) else getattr(obj, key)


def _cfg(cfg, section, key):
    return _get(_get(cfg, section), key)


def default_cfg(nq=7):
    """A test configuration with every attribute the reference reads (NOT erg's defaults).

    Gains: the symplectic-Euler prediction at dt = 1 ms is only stable if roughly
    dt·λ_max(M(q)⁻¹K_D) < 2 for every q reached. The URDF has no rotor inertia (armature), so the
    effective inertias get small (joint 7: ~6.5e-3 kg·m²; joints 1/3 with the arm folded onto
    their axis: ~0.02-0.04) and Franka's real-robot gains (K_D = 50…15) give dt·λ_max ≈ 2.3 at
    the start pose and much more elsewhere: the prediction diverges. With these gains the
    linearised step has spectral radius < 1 and dt·λ_max(M⁻¹K_D) ≤ 0.91 over 3000 random
    configurations (damping ratios ≈ 0.6-1 at the start pose).
    """
    ns = SimpleNamespace
    return ns(
        gains=ns(kp=np.array([400.0, 400.0, 400.0, 400.0, 150.0, 100.0, 40.0])[:nq],
                 kd=np.array([12.0, 12.0, 12.0, 12.0, 3.0, 2.5, 1.0])[:nq]),
        prediction=ns(horizon=0.5, dt=1e-3, mode="exact"),
        terminal=ns(kappa=1.0, energy_max=5.0),
        torque=ns(kappa=0.05, delta=0.5),
        joint_position=ns(kappa=10.0, delta=0.02),
        joint_speed=ns(kappa=5.0, delta=0.05),
        ee_speed=ns(kappa=5.0, v_max=1.7, omega_max=2.5, delta_linear=0.05, delta_angular=0.05),
        obstacles=ns(kappa=20.0, delta=0.02, zeta=0.15),
        self_collision=ns(kappa=20.0, delta=0.01, zeta=0.05),
        humans=ns(kappa=20.0, delta=0.05, zeta=0.3, approach_speed=0.0),
    )


# --------------------------------------------------------------------------------------------
# The reference DSM
# --------------------------------------------------------------------------------------------

@dataclass
class _Obstacle:
    index: int          # position in the obstacles list
    name: str
    group: str
    shape: object
    tf: object
    speed: float
    exempt: frozenset = field(default_factory=frozenset)


class ReferenceDSM:
    """Pinocchio + coal evaluation of docs/method.md §7 on one robot (the Panda by default).

    One pinocchio Data, one GeometryData and one coal request/result are reused throughout.
    """

    def __init__(self, model=None, geom_model=None, ee_frame_id=None, srdf_path=None,
                 exact_capsules=False):
        """``exact_capsules``: model each robot shape as one coal.Capsule between its two end
        sphere centres (docs/method.md §4.1: a cylinder with a sphere of its radius at each
        end is one capsule) instead of the union of the URDF's three pieces, which differ
        where a URDF rounds its angles (panda_hand's cylinder ends sit 6.4e-5 m off its spheres)."""
        if model is None:
            model, geom_model, ee_frame_id = panda_model()
            srdf_path = panda_paths()[1]
        self.model = model
        self.data = model.createData()
        self.geom_model = geom_model
        self.geom_data = pin.GeometryData(geom_model)
        self.ee = ee_frame_id
        self.shapes = robot_shapes(model, geom_model)
        self.self_pairs = self_collision_pairs(model, self.shapes, srdf_path)
        self.piece_geoms = [go.geometry for go in geom_model.geometryObjects]
        self.exact_capsules = exact_capsules
        self.capsules = [
            (coal.Capsule(sh.radius, float(np.linalg.norm(sh.p1 - sh.p0))),
             pin.SE3(_frame_z_along(sh.p1 - sh.p0), 0.5 * (sh.p0 + sh.p1)))
            for sh in self.shapes
        ]
        self.req = make_distance_request()
        self.res = coal.DistanceResult()
        self.q_min = model.lowerPositionLimit.copy()
        self.q_max = model.upperPositionLimit.copy()
        self.dq_max = model.velocityLimit.copy()
        self.tau_max = model.effortLimit.copy()

    # -- building blocks ---------------------------------------------------------------------

    def signed_distance(self, shape1, tf1, shape2, tf2):
        self.res.clear()
        d = coal.distance(shape1, tf1, shape2, tf2, self.req, self.res)
        if not d > -1e3:
            raise RuntimeError("coal failed on a distance query")
        if d < 0.0:
            d = _fix_sphere_cylinder_penetration(shape1, tf1, shape2, tf2, d)
        return d

    def piece_transforms(self, q):
        """World placements of every coal piece at q (as coal.Transform3s)."""
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geom_model, self.geom_data)
        return [coal.Transform3s(M.rotation, M.translation) for M in self.geom_data.oMg]

    def capsule_transforms(self):
        """World placements of the exact capsules, after ``piece_transforms``."""
        out = []
        for sh, (_, local) in zip(self.shapes, self.capsules):
            m = self.data.oMi[sh.joint] * local
            out.append(coal.Transform3s(m.rotation, m.translation))
        return out

    def shape_obstacle_distance(self, shape, tfs, ob):
        if self.exact_capsules:
            i = self.shapes.index(shape)
            return self.signed_distance(self.capsules[i][0], tfs[i], ob.shape, ob.tf)
        return min(self.signed_distance(self.piece_geoms[p], tfs[p], ob.shape, ob.tf)
                   for p in shape.pieces)

    def shape_shape_distance(self, sa, sb, tfs):
        if self.exact_capsules:
            a, b = self.shapes.index(sa), self.shapes.index(sb)
            return self.signed_distance(self.capsules[a][0], tfs[a], self.capsules[b][0], tfs[b])
        return min(self.signed_distance(self.piece_geoms[pa], tfs[pa], self.piece_geoms[pb],
                                        tfs[pb])
                   for pa in sa.pieces for pb in sb.pieces)

    def compile_obstacles(self, obstacles, human_speed=0.0):
        out = []
        for i, ob in enumerate(obstacles):
            shape, tf = obstacle_to_coal(ob)
            group = ob.get("group", "obstacles")
            if group not in ("obstacles", "humans"):
                raise ValueError(f"obstacle {i}: unknown group {group!r}")
            # a person's limb grows by its own speed bound plus the approach speed v_h
            speed = float(ob.get("speed", 0.0)) + (float(human_speed) if group == "humans" else 0.0)
            out.append(_Obstacle(i, ob.get("name", f"obstacle_{i}"), group, shape, tf, speed,
                                 frozenset(ob.get("exempt", ()))))
        return out

    def obstacle_pairs(self, compiled):
        """(shape index, compiled obstacle) pairs, exempt links skipped."""
        return [(s, ob) for ob in compiled for s, sh in enumerate(self.shapes)
                if sh.link not in ob.exempt]

    def energy(self, q, dq, q_v, kp):
        """Closed-loop energy ½ dqᵀ M(q) dq + ½ (q_v − q)ᵀ K_P (q_v − q)."""
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T          # crba fills the upper triangle
        e = q_v - q
        return 0.5 * dq @ M @ dq + 0.5 * e @ (kp * e)

    # -- the prediction ----------------------------------------------------------------------

    def rollout(self, q, dq, q_v, kp, kd, horizon, dt):
        """Symplectic-Euler prediction of the PD+g closed loop with q_v held constant.

        Returns t (N+1,), q (N+1, n), dq (N+1, n), tau (N+1, n); tau[N] uses the same formula.
        """
        model, data = self.model, self.data
        n_steps = int(round(horizon / dt))
        n = model.nv
        T = np.arange(n_steps + 1) * dt
        Q = np.empty((n_steps + 1, n))
        DQ = np.empty((n_steps + 1, n))
        TAU = np.empty((n_steps + 1, n))
        qk = np.array(q, dtype=float)
        dqk = np.array(dq, dtype=float)
        for k in range(n_steps + 1):
            g = pin.computeGeneralizedGravity(model, data, qk)
            tau = kp * (q_v - qk) - kd * dqk + g
            Q[k], DQ[k], TAU[k] = qk, dqk, tau
            if k < n_steps:
                ddq = pin.aba(model, data, qk, dqk, tau)      # M⁻¹(τ − C dq − g)
                dqk = dqk + dt * ddq
                qk = qk + dt * dqk
        return T, Q, DQ, TAU

    # -- the margin --------------------------------------------------------------------------

    def evaluate(self, q, dq, q_v, obstacles, cfg):
        model, data = self.model, self.data
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        q_v = np.asarray(q_v, dtype=float)
        n = model.nv
        kp = np.broadcast_to(np.asarray(_cfg(cfg, "gains", "kp"), dtype=float), (n,))
        kd = np.broadcast_to(np.asarray(_cfg(cfg, "gains", "kd"), dtype=float), (n,))
        horizon = float(_cfg(cfg, "prediction", "horizon"))
        dt = float(_cfg(cfg, "prediction", "dt"))
        e_max = _cfg(cfg, "terminal", "energy_max")
        if isinstance(e_max, str):
            raise ValueError("the reference DSM needs a numeric terminal.energy_max")

        T, Q, DQ, TAU = self.rollout(q, dq, q_v, kp, kd, horizon, dt)
        n_samples = len(T)

        compiled = self.compile_obstacles(obstacles, _cfg(cfg, "humans", "approach_speed"))
        pairs = self.obstacle_pairs(compiled)
        is_human = np.array([ob.group == "humans" for _, ob in pairs], dtype=bool)
        speeds = np.array([ob.speed for _, ob in pairs])

        d_obs = np.empty((n_samples, len(pairs)))
        d_self = np.empty((n_samples, len(self.self_pairs)))
        lin = np.empty(n_samples)
        ang = np.empty(n_samples)
        for k in range(n_samples):
            qk, dqk = Q[k], DQ[k]
            J = pin.computeFrameJacobian(model, data, qk, self.ee, pin.LOCAL_WORLD_ALIGNED)
            twist = J @ dqk
            lin[k] = np.linalg.norm(twist[:3])
            ang[k] = np.linalg.norm(twist[3:])
            tfs = self.piece_transforms(qk)
            if self.exact_capsules:
                tfs = self.capsule_transforms()
            for j, (s, ob) in enumerate(pairs):
                d_obs[k, j] = self.shape_obstacle_distance(self.shapes[s], tfs, ob)
            for j, (a, b) in enumerate(self.self_pairs):
                d_self[k, j] = self.shape_shape_distance(self.shapes[a], self.shapes[b], tfs)

        def kappa(c):
            return float(_cfg(cfg, c, "kappa"))

        def delta(c, key="delta"):
            return float(_cfg(cfg, c, key))

        margins = {
            "torque": np.min(np.minimum(self.tau_max - TAU, TAU + self.tau_max), axis=1)
            - delta("torque"),
            "joint_position": np.min(np.minimum(self.q_max - Q, Q - self.q_min), axis=1)
            - delta("joint_position"),
            "joint_speed": np.min(self.dq_max - np.abs(DQ), axis=1) - delta("joint_speed"),
            "ee_linear_speed": float(_cfg(cfg, "ee_speed", "v_max")) - lin
            - delta("ee_speed", "delta_linear"),
            "ee_angular_speed": float(_cfg(cfg, "ee_speed", "omega_max")) - ang
            - delta("ee_speed", "delta_angular"),
        }
        gains = {"torque": kappa("torque"), "joint_position": kappa("joint_position"),
                 "joint_speed": kappa("joint_speed"), "ee_linear_speed": kappa("ee_speed"),
                 "ee_angular_speed": kappa("ee_speed")}

        # distance classes: margin(k) = min_j (d_j(k) − s_j t_k) − δ; the limiting pair is kept
        pair_of = {}
        grown = d_obs - speeds[None, :] * T[:, None]
        for cls, mask in (("obstacles", ~is_human), ("humans", is_human)):
            if mask.any():
                sub = grown[:, mask]
                margins[cls] = sub.min(axis=1) - delta(cls)
                pair_of[cls] = (np.flatnonzero(mask), sub.argmin(axis=1))
                gains[cls] = kappa(cls)
        if self.self_pairs:
            margins["self_collision"] = d_self.min(axis=1) - delta("self_collision")
            pair_of["self_collision"] = (np.arange(len(self.self_pairs)), d_self.argmin(axis=1))
            gains["self_collision"] = kappa("self_collision")

        e_n = float(self.energy(Q[-1], DQ[-1], q_v, kp))
        classes = {}
        samples = {}
        for c in CLASS_NAMES:
            if c == "terminal":
                classes[c] = kappa("terminal") * (float(e_max) - e_n)
                samples[c] = n_samples - 1
            elif c in margins:
                classes[c] = gains[c] * float(margins[c].min())
                samples[c] = int(np.argmin(margins[c]))
            else:
                classes[c] = math.inf
                samples[c] = None

        limiting = min(CLASS_NAMES, key=lambda c: classes[c])   # min keeps the first tie
        k_lim = samples[limiting]
        limiting_pair = None
        if limiting in pair_of:
            cols, arg = pair_of[limiting]
            j = int(cols[arg[k_lim]])
            if limiting == "self_collision":
                a, b = self.self_pairs[j]
                limiting_pair = (self.shapes[a].name, self.shapes[b].name)
            else:
                s, ob = pairs[j]
                limiting_pair = (self.shapes[s].name, ob.name)

        return {
            "delta": max(0.0, min(classes.values())),
            "classes": classes,
            "limiting_class": limiting,
            "limiting_sample": k_lim,
            "limiting_pair": limiting_pair,
            "samples": samples,
            "margins": margins,                      # raw per-sample margins (before κ)
            "t": T,
            "q": Q,
            "dq": DQ,
            "tau": TAU,
            "obstacle_pairs": [(self.shapes[s].name, ob.name) for s, ob in pairs],
            "obstacle_distances": d_obs,             # (N+1, n_pairs) signed distances
            "self_pairs": [(self.shapes[a].name, self.shapes[b].name)
                           for a, b in self.self_pairs],
            "self_distances": d_self,                # (N+1, n_self_pairs)
            "energy_terminal": e_n,
        }


@functools.lru_cache(maxsize=1)
def default_reference():
    """The Panda ReferenceDSM, built once."""
    return ReferenceDSM()


def reference_dsm(q, dq, q_v, obstacles, cfg, ref=None):
    """docs/method.md §7 evaluated from its definition (see ``ReferenceDSM.evaluate``).

    ``obstacles``: list of dicts in the ``erg.benchmark.OBSTACLES`` format; ``cfg``: object or
    nested dicts with the TOML attribute names of ``erg.Config``. ``ref`` defaults to the Panda.
    Returns a dict with ``delta``, ``classes`` {name: Δ_c} (absent classes: +inf),
    ``limiting_class``, ``limiting_sample``, ``limiting_pair``, the trajectory ``t``, ``q``,
    ``dq``, ``tau`` and the per-sample raw margins / distances.
    """
    return (ref or default_reference()).evaluate(q, dq, q_v, obstacles, cfg)
