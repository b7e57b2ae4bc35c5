"""The simulated arm on a second, independent physics engine: MuJoCo.

``erg.plant.Plant`` (Pinocchio) and :class:`MujocoPlant` read the same URDF and take the
same mismatch options; ``[plant] engine = "mujoco"`` in a scenario selects this one. Its
rigid-body dynamics (MuJoCo's own URDF reader, composite-rigid-body mass matrix and
recursive Newton-Euler bias), its friction model and its integrator are MuJoCo's, so a
run that is safe on both engines does not owe its safety to one engine's arithmetic.

At load, MuJoCo's mass matrix and gravity torques are checked against erg's own model
(``erg.Robot``, Rust) of the same URDF at a few configurations, before any mismatch is
applied: a URDF that the two read differently (an inertia frame, a fused body, a locked
joint) raises instead of simulating some other arm. On the Panda they agree to ~1e-15
(M) and ~1e-14 N·m (g).

Model (MuJoCo's, set up to match ``Plant``'s where they map):

* The fingers (``locked_joints``) are welded at their position, the joint removed.
* No contacts and no joint stops: the plant moves wherever the torques take it; the
  metrics judge collisions and joint ranges. The URDF's joint damping and friction are
  replaced by the arguments, as in ``Plant``.
* Viscous friction is MuJoCo's joint damping, Coulomb friction its ``frictionloss``:
  dry friction solved by the constraint solver (with stiction, as stiff as MuJoCo
  allows), not ``Plant``'s tanh-smoothed one — a deliberately different model of the
  same effect.
* The torque is applied each tick as ``qfrc_applied``, held over ``substeps`` MuJoCo
  steps of ``dt / substeps``.
* Integrator: MuJoCo's ``Euler``, which is semi-implicit (velocity first, then position
  from the new velocity) — the scheme of ``Plant`` and of the DSM's prediction
  (docs/method.md §7.1), so that for an ideal plant the two engines differ only by their
  dynamics, and the frictionless arm's energy stays bounded — and implicit in joint
  damping, so viscous friction is stable at any value (frictionloss is implicit through
  the solver). RK4 is neither; ``implicitfast`` adds implicit Coriolis terms that 1 kHz
  does not need.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ._core import Robot
from .plant import _PANDA_LOCKED, _PANDA_URDF, SimulatedArm, _check_options, _payload, _per_joint
from .robots import example_robot_data_dir

__all__ = ["AGREEMENT_TOLERANCE", "CCD_TOLERANCE", "DISTANCE_MAX", "DISTANCE_STRIDE", "MujocoDistances", "MujocoPlant",
           "distance_metrics"]

#: Relative tolerance of the load-time check: max |M_mujoco − M_erg| <= tol · max |M_erg|,
#: and the same for g. The Panda agrees to ~1e-14 relative; a misread inertia does not.
AGREEMENT_TOLERANCE = 1e-9

# Name of the body that carries the payload, a child of ``payload_frame``'s body.
_PAYLOAD_BODY = "erg_payload"


class MujocoPlant(SimulatedArm):
    """MuJoCo forward dynamics of an arm, with model mismatch, friction, torque
    saturation, measurement noise and delay: read and commanded as ``erg.plant.Plant``.

    Args:
        urdf: path of the URDF.
        locked_joints: {joint name: position} of 1-DoF joints welded at that position.
        payload_frame: the link (MuJoCo body) carrying the payload (required if
            ``payload_mass`` > 0).
        payload_mass, payload_com, payload_inertia, mass_scale, viscous, coulomb, substeps,
        dt, seed, noise_q, noise_dq, delay_ticks, armature: as in ``erg.plant.Plant``.

    Attributes:
        model, data: the MuJoCo model (with the mismatch) and its data.
        agreement: {"mass_matrix", "gravity"}: the largest relative disagreement with
            erg's model found by the load-time check.

    Raises:
        ValueError: on any invalid argument, unknown joint or link, a joint that is not
            1-DoF, or a URDF whose dynamics MuJoCo and erg read differently.
    """

    def __init__(
        self,
        urdf,
        locked_joints: dict[str, float] | None = None,
        *,
        payload_frame: str | None = None,
        payload_mass: float = 0.0,
        payload_com=(0.0, 0.0, 0.0),
        payload_inertia=None,
        mass_scale: float = 1.0,
        viscous=0.0,
        coulomb=0.0,
        substeps: int = 1,
        dt: float = 1e-3,
        seed: int | None = None,
        noise_q=0.0,
        noise_dq=0.0,
        delay_ticks: int = 0,
        armature=0.0,
    ):
        _check_options(mass_scale, substeps, dt, delay_ticks)
        locked = dict(locked_joints or {})
        spec = _load_spec(urdf, locked)
        try:
            nominal = spec.compile()
        except ValueError as exc:
            raise ValueError(f"MuJoCo cannot compile {urdf}: {exc}") from None
        types = set(nominal.jnt_type.tolist())
        if not types <= {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}:
            raise ValueError("MujocoPlant supports only 1-DoF joints (hinge or slide)")
        self.agreement = _check_against_erg(nominal, Robot.from_urdf(Path(urdf), locked_joints=locked or None))

        if mass_scale != 1.0:
            for body in spec.bodies[1:]:  # not the world
                body.mass *= mass_scale
                body.inertia = np.asarray(body.inertia) * mass_scale
        if payload_mass != 0.0:
            _add_payload(spec, payload_frame, payload_mass, payload_com, payload_inertia)
        try:
            self.model = spec.compile()
        except ValueError as exc:  # the only new element is the payload
            raise ValueError(f"payload_inertia is not one MuJoCo accepts (principal moments "
                             f"A + B >= C): {exc}") from None
        self.data = mujoco.MjData(self.model)
        self._energy_data = mujoco.MjData(self.model)  # energy() must not touch the stepped data

        m = self.model
        self._setup([m.joint(i).name for i in range(m.njnt)], m.jnt_actfrcrange[:, 1], dt=dt,
                    substeps=substeps, seed=seed, viscous=viscous, coulomb=coulomb, noise_q=noise_q,
                    noise_dq=noise_dq, delay_ticks=delay_ticks)
        m.opt.timestep = self.dt / self.substeps
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_LIMIT)
        m.dof_damping[:] = self.viscous
        m.dof_frictionloss[:] = self.coulomb
        # MuJoCo's default friction softness (time constant 0.02 s, impedance 0.9–0.95)
        # lets a Panda held by 100 N·m of friction creep at 0.17 rad/s; the stiffest
        # stable setting (a time constant of two steps, impedance 0.99) creeps at
        # 1.6 mrad/s, as Plant's tanh model does (2.2 mrad/s).
        m.dof_solref[:] = (2.0 * m.opt.timestep, 1.0)
        m.dof_solimp[:, :2] = 0.99
        m.dof_armature[:] = _per_joint(armature, self.nq, "armature")
        m.jnt_stiffness[:] = 0.0
        self.reset(np.zeros(self.nq))

    @classmethod
    def panda(cls, **kwargs) -> "MujocoPlant":
        """The Franka Emika Panda (fingers locked at 0, payload on "panda_hand_tcp"),
        from the URDF ``erg.panda()`` and ``erg.plant.Plant.panda()`` use.

        Args:
            **kwargs: any keyword argument of :class:`MujocoPlant`.
        """
        kwargs.setdefault("payload_frame", "panda_hand_tcp")
        return cls(example_robot_data_dir() / _PANDA_URDF, _PANDA_LOCKED, **kwargs)

    def reset(self, q, dq=None) -> None:
        """As ``erg.plant.Plant.reset``; MuJoCo's data (solver warm start included) too,
        so that a run repeats bit for bit."""
        super().reset(q, dq)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self._q
        self.data.qvel[:] = self._dq

    def _advance(self, tau: np.ndarray) -> None:
        m, d = self.model, self.data
        d.qfrc_applied[:] = tau
        for _ in range(self.substeps):
            mujoco.mj_step(m, d)
        self._q, self._dq = d.qpos.copy(), d.qvel.copy()

    def energy(self) -> float:
        """Total mechanical energy of the true state (kinetic, rotors included, + gravity potential), J."""
        m, d = self.model, self._energy_data
        d.qpos[:], d.qvel[:] = self._q, self._dq
        mujoco.mj_forward(m, d)
        m_dq = np.zeros(m.nv)
        mujoco.mj_mulM(m, d, m_dq, d.qvel)  # M q̇, the rotors' armature included
        # The bodies fixed to the world (the base link) carry no energy, as in Pinocchio.
        moving = m.body_weldid != 0
        return float(0.5 * d.qvel @ m_dq - m.body_mass[moving] @ (d.xipos[moving] @ m.opt.gravity))


def _load_spec(urdf, locked: dict[str, float]) -> mujoco.MjSpec:
    """The URDF as a MuJoCo spec, inertias as written, ``locked`` joints welded."""
    path = Path(urdf)
    if not path.is_file():
        raise ValueError(f"URDF file not found: {path}")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise ValueError(f"MuJoCo cannot read {path}: {exc}") from None
    # Every link its own body with its URDF inertial (no fusing, no inertia from the
    # geometry, no balancing): the model erg reads. Meshes are visual only here.
    spec.compiler.fusestatic = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.balanceinertia = False
    spec.compiler.discardvisual = True
    for body in spec.bodies:
        full = np.asarray(body.fullinertia, dtype=np.float64)
        if not np.isnan(full[0]):
            body.inertia, body.iquat = _principal_axes(np.array(
                [[full[0], full[3], full[4]], [full[3], full[1], full[5]], [full[4], full[5], full[2]]]))
            body.fullinertia = [np.nan, 0.0, 0.0, 0.0, 0.0, 0.0]  # unset: the diagonal form holds
    joints = {joint.name: (joint, body) for body in spec.bodies for joint in body.joints}
    unknown = [name for name in locked if name not in joints]
    if unknown:
        raise ValueError(f"unknown locked joints: {unknown}")
    # URDF mimic joints become equality constraints, which must go with their joints.
    for eq in list(spec.equalities):
        if eq.type == mujoco.mjtEq.mjEQ_JOINT and {eq.name1, eq.name2} & set(locked):
            _delete(spec, eq)
    for name, value in locked.items():
        _weld(spec, *joints[name], float(value))
    return spec


def _delete(spec: mujoco.MjSpec, element) -> None:
    """Remove ``element`` from ``spec``: ``MjSpec.delete`` in MuJoCo 4, the element's own
    ``delete`` in MuJoCo 3."""
    if hasattr(spec, "delete"):
        spec.delete(element)
    else:
        element.delete()


def _weld(spec: mujoco.MjSpec, joint, body, value: float) -> None:
    """Remove ``joint`` (hinge or slide) of ``body``, the body moved to where ``value`` puts it."""
    axis = np.asarray(joint.axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    quat = np.asarray(body.quat, dtype=np.float64)
    if joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
        shift = axis * value
    elif joint.type == mujoco.mjtJoint.mjJNT_HINGE:
        # A rotation by ``value`` about the axis through the joint's position p: the
        # body frame turns by R and moves by p − R p (in body coordinates).
        turn = np.zeros(4)
        mujoco.mju_axisAngle2Quat(turn, axis, value)
        p, rp = np.asarray(joint.pos, dtype=np.float64), np.zeros(3)
        mujoco.mju_rotVecQuat(rp, p, turn)
        shift = p - rp
        new_quat = np.zeros(4)
        mujoco.mju_mulQuat(new_quat, quat, turn)
        body.quat = new_quat
    else:
        raise ValueError(f"locked joint {joint.name!r} is not a 1-DoF joint")
    moved = np.zeros(3)
    mujoco.mju_rotVecQuat(moved, shift, quat)
    body.pos = np.asarray(body.pos) + moved
    _delete(spec, joint)


def _add_payload(spec: mujoco.MjSpec, frame_name, mass, com, inertia) -> None:
    """The payload as a body welded to ``frame_name``'s; MuJoCo composes the inertias."""
    body = next((b for b in spec.bodies if b.name == frame_name), None)
    if not isinstance(frame_name, str) or body is None:
        raise ValueError(f"payload_frame must name a link of the model, got {frame_name!r}")
    com, inertia = _payload(mass, com, inertia)
    moments, iquat = _principal_axes(inertia)
    body.add_body(name=_PAYLOAD_BODY, pos=com, mass=float(mass), explicitinertial=True, ipos=np.zeros(3),
                  iquat=iquat, inertia=moments)


def _principal_axes(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A symmetric (3, 3) inertia as MuJoCo stores one: principal moments (3,) and the
    quaternion (4,) of the principal axes. Done here, to rounding, because MuJoCo 3's own
    decomposition (of a URDF's or ``fullinertia``'s full inertia) loses up to 7e-7 of the
    Panda's link 1, and because a point mass (or rod) has zero moments, which a full
    inertia may not have but a diagonal one may."""
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0.0:
        axes[:, 0] = -axes[:, 0]
    iquat = np.zeros(4)
    mujoco.mju_mat2Quat(iquat, axes.flatten())
    return np.maximum(moments, 0.0), iquat


def mass_matrix(model: mujoco.MjModel, data: mujoco.MjData, q) -> np.ndarray:
    """MuJoCo's joint-space mass matrix M(q) (nv, nv), armature included; ``data`` is overwritten."""
    data.qpos[:], data.qvel[:] = q, 0.0
    mujoco.mj_forward(model, data)
    # Column by column with mj_mulM: its signature is the same in MuJoCo 3 and 4
    # (mj_fullM's is not).
    out, unit, col = np.zeros((model.nv, model.nv)), np.zeros(model.nv), np.zeros(model.nv)
    for i in range(model.nv):
        unit[:] = 0.0
        unit[i] = 1.0
        mujoco.mj_mulM(model, data, col, unit)
        out[:, i] = col
    return out


def gravity(model: mujoco.MjModel, data: mujoco.MjData, q) -> np.ndarray:
    """MuJoCo's gravity torques g(q) (nv,): the bias force at rest; ``data`` is overwritten."""
    data.qpos[:], data.qvel[:] = q, 0.0
    mujoco.mj_forward(model, data)
    return data.qfrc_bias.copy()


def _check_against_erg(model: mujoco.MjModel, robot: Robot) -> dict[str, float]:
    """The largest relative disagreement of M(q) and g(q) with erg's ``robot`` at the
    middle of the joint ranges and four seeded random configurations; ValueError beyond
    :data:`AGREEMENT_TOLERANCE`."""
    names = [model.joint(i).name for i in range(model.njnt)]
    if names != list(robot.joint_names):
        raise ValueError(f"MuJoCo's joints {names} are not erg's {list(robot.joint_names)}")
    data = mujoco.MjData(model)
    q_min, q_max = np.asarray(robot.q_min), np.asarray(robot.q_max)
    rng = np.random.default_rng(0)
    worst = {"mass_matrix": 0.0, "gravity": 0.0}
    for q in [0.5 * (q_min + q_max)] + [rng.uniform(q_min, q_max) for _ in range(4)]:
        M_erg, g_erg = np.asarray(robot.mass_matrix(q)), np.asarray(robot.gravity(q))
        dM = np.abs(mass_matrix(model, data, q) - M_erg).max() / np.abs(M_erg).max()
        dg = np.abs(gravity(model, data, q) - g_erg).max() / max(np.abs(g_erg).max(), 1.0)
        worst["mass_matrix"], worst["gravity"] = max(worst["mass_matrix"], dM), max(worst["gravity"], dg)
        if dM > AGREEMENT_TOLERANCE or dg > AGREEMENT_TOLERANCE:
            raise ValueError(
                f"MuJoCo's and erg's dynamics of this URDF disagree at q = {np.round(q, 4).tolist()}: "
                f"relative |ΔM| = {dM:.2e}, |Δg| = {dg:.2e} (tolerance {AGREEMENT_TOLERANCE:g})"
            )
    return worst


# --------------------------------------------------------------------------
# Collision truth: MuJoCo's own distances to the obstacles and people
# --------------------------------------------------------------------------

#: ``mj_geomDistance`` evaluates every arm geom against every obstacle: ~40 x K calls, so
#: a run's distances are taken every this many ticks (10 ms at 1 kHz).
DISTANCE_STRIDE = 10
#: Distances beyond this (m) are reported as this (MuJoCo's ``distmax``).
DISTANCE_MAX = 1.0
#: MuJoCo's convex-collision tolerance for the distances (its default, 1e-6, is off by up
#: to ~1 mm on cylinder pairs).
CCD_TOLERANCE = 1e-10

_GEOM = {"sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
         "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "box": mujoco.mjtGeom.mjGEOM_BOX,
         "wall": mujoco.mjtGeom.mjGEOM_PLANE}


def _geom_place(kind: str, args: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pos, quat, size) of a MuJoCo geom equal to the erg obstacle ``kind`` with the
    ``erg.Scene.add_<kind>`` arguments ``args``."""
    quat, size = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
    if kind == "sphere":
        return np.asarray(args["center"], dtype=np.float64), quat, np.array([args["radius"], 0.0, 0.0])
    if kind in ("capsule", "cylinder"):
        p0, p1 = np.asarray(args["p0"], dtype=np.float64), np.asarray(args["p1"], dtype=np.float64)
        axis = p1 - p0
        mujoco.mju_quatZ2Vec(quat, axis)
        return 0.5 * (p0 + p1), quat, np.array([args["radius"], 0.5 * np.linalg.norm(axis), 0.0])
    if kind == "box":
        T = np.asarray(args["pose"], dtype=np.float64)
        mujoco.mju_mat2Quat(quat, T[:3, :3].flatten())
        return T[:3, 3].copy(), quat, np.asarray(args["half_extents"], dtype=np.float64)
    # A wall's forbidden side n·p > offset is the inside (z < 0) of a plane whose z axis is −n.
    n = np.asarray(args["normal"], dtype=np.float64)
    unit = n / np.linalg.norm(n)
    mujoco.mju_quatZ2Vec(quat, -unit)
    return unit * (args["offset"] / np.linalg.norm(n)), quat, size


class MujocoDistances:
    """MuJoCo's own signed distances between the arm — the collision geoms its URDF
    reader makes (a Panda capsule is a cylinder and two spheres there) — and a scenario's
    obstacles and people, as MuJoCo geoms (walls as planes), by ``mj_geomDistance`` with
    a tight convex-collision tolerance (:data:`CCD_TOLERANCE`). Independent of erg's
    geometry: a second opinion on every contact.

    Args:
        scenario: an ``erg.scenarios.Scenario`` (its obstacles, with their ``exempt``
            links, and its people).
        urdf, locked_joints: the arm, as for :class:`MujocoPlant` (default: the Panda's).
    """

    def __init__(self, scenario, urdf=None, locked_joints: dict[str, float] | None = None):
        urdf = example_robot_data_dir() / _PANDA_URDF if urdf is None else urdf
        spec = _load_spec(urdf, dict(_PANDA_LOCKED if locked_joints is None else locked_joints))
        self.scenario = scenario
        # (kind, exempt link names, is a person's limb) per added geom, in scene order.
        self._others: list[tuple[str, tuple[str, ...], bool]] = []
        for ob in scenario.obstacles:
            self._add(spec, ob.kind, ob.scene_args())
            self._others.append((ob.kind, tuple(ob.exempt), False))
        for person in scenario.humans:
            for limb in person.human.limbs:
                kind = "sphere" if len(limb.joints) == 1 else "capsule"
                self._add(spec, kind, self._limb_args(person.human, limb, person.human.keypoints))
                self._others.append((kind, (), True))
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        m.opt.ccd_tolerance = CCD_TOLERANCE
        m.opt.ccd_iterations = max(int(m.opt.ccd_iterations), 1000)
        self._arm = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0]
        self._world = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0]
        # The compiler marks a geom placed like its body ("sameframe") and then ignores its
        # pos and quat; these ones move.
        m.geom_sameframe[self._world] = 0
        links = [m.body(m.geom_bodyid[g]).name for g in self._arm]
        self._pairs = [[a for a, link in zip(self._arm, links) if link not in exempt]
                       for _, exempt, _ in self._others]

    @staticmethod
    def _add(spec: mujoco.MjSpec, kind: str, args: dict) -> None:
        pos, quat, size = _geom_place(kind, args)
        # A plane's size only draws it; the others get their real size at each place().
        spec.worldbody.add_geom(type=_GEOM[kind], pos=pos, quat=quat,
                                size=size if kind != "wall" else [1.0, 1.0, 1.0])

    @staticmethod
    def _limb_args(human, limb, keypoints: np.ndarray) -> dict:
        names = human.keypoint_names
        points = [keypoints[names.index(j)] for j in limb.joints]
        if len(points) == 1:
            return {"center": points[0], "radius": limb.radius}
        return {"p0": points[0], "p1": points[1], "radius": limb.radius}

    def _place(self, t: float) -> None:
        """Move the obstacles and people to where the scenario has them at ``t`` (s)."""
        m = self.model
        places = [(ob.kind, ob.scene_args(t)) for ob in self.scenario.obstacles]
        for person in self.scenario.humans:
            keypoints = person.keypoints_at(t)
            for limb in person.human.limbs:
                places.append(("sphere" if len(limb.joints) == 1 else "capsule",
                               self._limb_args(person.human, limb, keypoints)))
        for g, (kind, args) in zip(self._world, places):
            pos, quat, size = _geom_place(kind, args)
            m.geom_pos[g], m.geom_quat[g] = pos, quat
            if kind != "wall":
                m.geom_size[g] = size
                m.geom_rbound[g] = size[0] + size[1] if kind != "box" else np.linalg.norm(size)

    def min_distances(self, q, t: float = 0.0) -> tuple[float, float]:
        """(obstacles, people included; people only) smallest signed distance, m, of the
        arm at ``q`` (rad) to the scene at time ``t`` (s); capped at :data:`DISTANCE_MAX`
        (people only: inf without people)."""
        m, d = self.model, self.data
        self._place(t)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        best, people = DISTANCE_MAX, np.inf if not self.scenario.humans else DISTANCE_MAX
        for g, (_, _, limb), arm in zip(self._world, self._others, self._pairs):
            for a in arm:
                dist = mujoco.mj_geomDistance(m, d, a, g, DISTANCE_MAX, None)
                best = min(best, dist)
                if limb:
                    people = min(people, dist)
        return best, people


def distance_metrics(scenario, log: dict) -> dict:
    """MuJoCo's own distances over a run (every :data:`DISTANCE_STRIDE` ticks), for
    ``metrics.json`` beside erg's.

    Args:
        scenario: what was run.
        log: its per-tick arrays (``t``, ``q``, ``min_obstacle_distance``, ``min_human_distance``).

    Returns:
        ``stride``, ``ccd_tolerance``, ``distance_max`` (m); per class (``obstacles``,
        people included, and ``humans``): ``worst_margin`` (m, None without such
        obstacles) and ``worst_time`` (s), ``violations`` (checked ticks with a negative
        distance) and ``first_violation`` (s); ``max_disagreement`` (m): the largest
        |MuJoCo − erg| of the obstacle distance over the checked ticks where erg's is
        below ``distance_max`` and both are apart (>= 0; where shapes overlap the two
        measure penetration differently: a Panda capsule is three geoms in MuJoCo).
    """
    truth = MujocoDistances(scenario)
    ticks = np.arange(0, log["t"].size, DISTANCE_STRIDE)
    t = log["t"][ticks]
    both = np.array([truth.min_distances(log["q"][k], log["t"][k]) for k in ticks]).reshape(-1, 2)
    out = {"stride": DISTANCE_STRIDE, "ccd_tolerance": CCD_TOLERANCE, "distance_max": DISTANCE_MAX}
    for name, column, present in (("obstacles", 0, bool(scenario.obstacles or scenario.humans)),
                                  ("humans", 1, bool(scenario.humans))):
        d = both[:, column]
        bad = np.flatnonzero(d < 0.0)
        k = int(np.argmin(d)) if present and d.size else None
        out[name] = {"worst_margin": None if k is None else float(d[k]),
                     "worst_time": None if k is None else float(t[k]),
                     "violations": int(bad.size), "first_violation": float(t[bad[0]]) if bad.size else None}
    erg_d = log["min_obstacle_distance"][ticks]
    near = (erg_d < DISTANCE_MAX) & (erg_d >= 0.0) & (both[:, 0] >= 0.0)
    out["max_disagreement"] = float(np.abs(both[near, 0] - erg_d[near]).max()) if near.any() else None
    return out
