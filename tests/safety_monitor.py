"""Independent safety monitor for closed-loop runs: the plant's true state judged with
Pinocchio (limits, kinematics) and coal (distances), never with erg's own code.

``SafetyMonitor.check(t, q, dq, tau, obstacles)`` takes a run's per-tick true state and
commanded torque and returns a :class:`Report`: the worst ratio of every limit (torque,
joint speed, end-effector linear and angular speed), the smallest joint-range margin, and
lower bounds on the smallest robot–obstacle, robot–person and self distance over every
tick.

Distances every tick, conservatively and cheaply
------------------------------------------------
Each pair (robot capsule × obstacle, or a self pair from the SRDF) keeps the last distance
coal computed for it, ``d_c``, at a reference tick ``c``. Between ``q_c`` and ``q_k`` every
point of a robot shape moves at most ``L = Σ_j r_j |q_k,j − q_c,j|`` — ``r_j`` the shape's
lever arm about joint ``j``: for a revolute joint the distance from the joint origin to the
farthest point of the shape, bounded by the joint offsets down the chain (Pinocchio's
``jointPlacements``) plus the shape's reach from its own joint — and a moved obstacle's
points move at most ``D`` (its end points' displacement plus its radius change). A signed
distance between two sets is 1-Lipschitz in how far their points move, so at tick ``k``

    d_k ≥ d_c − L − D          (self pairs: both shapes' L)

That lower bound is what is recorded at tick ``k``; whenever it falls more than
``max(abs_tol, rel_tol · d_c)`` below ``d_c`` the pair is recomputed with coal at tick
``k`` (the bound is then exact). The recorded minima are therefore provable lower bounds
of the true minima over the ticks, within ``max(abs_tol, rel_tol · d)`` of them, and
``Report.*_exact`` gives the coal value at the tick where the bound was smallest (an
upper bound of the true minimum). ``test_safety_monitor.py`` checks the lever arms against
point speeds from Pinocchio's Jacobians and the bound against coal at every tick.

Robot shapes are the reference's exact capsules (``ReferenceDSM(exact_capsules=True)``,
built from the URDF's cylinder + end spheres); obstacles are the ``erg.benchmark`` /
``scene.obstacles()`` dicts converted by ``reference_dsm.obstacle_to_coal``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

import reference_dsm

# Control vector of an obstacle's geometry: two points (6), a radius, then a direction
# (3, cylinders) that must not change unnoticed. Walls carry normal·offset as both points.
_CTRL = 10
# Ticks a pair looks ahead at a time.
WINDOW = 256


def _control(ob: dict) -> np.ndarray:
    kind = ob["kind"]
    c = np.zeros(_CTRL)
    if kind == "sphere":
        c[0:3] = c[3:6] = ob["center"]
        c[6] = ob["radius"]
    elif kind in ("capsule", "cylinder"):
        p0, p1 = np.asarray(ob["p0"], float), np.asarray(ob["p1"], float)
        c[0:3], c[3:6], c[6] = p0, p1, ob["radius"]
        if kind == "cylinder":
            c[7:10] = (p1 - p0) / np.linalg.norm(p1 - p0)
    elif kind == "wall":
        n = np.asarray(ob["normal"], float)
        n = n / np.linalg.norm(n)
        c[0:3] = c[3:6] = n * float(ob["offset"])
        c[7:10] = n
    elif kind == "box":
        pose = np.asarray(ob["pose"], float)
        c[0:3] = c[3:6] = pose[:3, 3]
        c[6] = float(np.linalg.norm(ob["half_extents"]))
        c[7:10] = pose[:3, :3] @ np.array([1.0, 2.0, 3.0])  # any change of rotation shows
    else:
        raise ValueError(f"unknown obstacle kind {kind!r}")
    return c


def _norms(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", a, a))


def _displacement(now: np.ndarray, ref: np.ndarray, kind: str) -> np.ndarray:
    """(T,) how far any point of one obstacle can have moved from control vector ``ref``
    (_CTRL,) to each of ``now`` (T, _CTRL)."""
    delta = now - ref
    d = np.maximum(_norms(delta[:, 0:3]), _norms(delta[:, 3:6])) + np.abs(delta[:, 6])
    turned = _norms(delta[:, 7:10])
    # cylinders: a rim point turns with the axis by at most r·|Δu|; walls and boxes that
    # turn are recomputed (their points may move arbitrarily far)
    if kind == "cylinder":
        return d + np.maximum(now[:, 6], ref[6]) * turned
    return np.where(turned > 1e-12, np.inf, d)


def _frame_z_along(z: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector z (np.cross is slow on 3-vectors)."""
    x = np.array([0.0, z[2], -z[1]]) if abs(z[0]) < 0.9 else np.array([-z[2], 0.0, z[0]])
    x /= math.sqrt(x @ x)
    y = np.array([z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]])
    return np.column_stack((x, y, z))


def _coal_of(kind: str, c: np.ndarray):
    """The coal shape and placement of a moving sphere, capsule, cylinder or wall from its
    control vector (the conventions of ``reference_dsm.obstacle_to_coal``)."""
    if kind == "sphere":
        return coal.Sphere(float(c[6])), coal.Transform3s(np.eye(3), c[0:3].copy())
    if kind == "wall":
        return reference_dsm.obstacle_to_coal({"kind": kind, "normal": c[7:10], "offset": float(c[7:10] @ c[0:3])})
    axis = c[3:6] - c[0:3]
    length = math.sqrt(axis @ axis)
    shape = (coal.Cylinder if kind == "cylinder" else coal.Capsule)(float(c[6]), length)
    return shape, coal.Transform3s(_frame_z_along(axis / length), 0.5 * (c[0:3] + c[3:6]))


@dataclass
class Report:
    """Worst values over a run (ratios: 1 is the limit; distances in m, inf: no pair)."""

    ticks: int
    torque: float           # max_i |τ_i| / τ_max,i, commanded torque
    joint_speed: float      # max_i |q̇_i| / q̇_max,i
    ee_linear: float        # ‖v_ee‖ / v_max
    ee_angular: float       # ‖ω_ee‖ / ω_max
    range_margin: float     # min_i min(q_i − q_min,i, q_max,i − q_i), rad
    min_obstacle: float     # lower bound over every tick (static and moving obstacles)
    min_human: float        # lower bound over every tick (the "humans" group)
    min_self: float         # lower bound over every tick
    min_obstacle_exact: float = math.inf  # coal at the tick of the smallest bound
    min_human_exact: float = math.inf
    min_self_exact: float = math.inf
    coal_calls: int = 0
    worst_ticks: dict = field(default_factory=dict)

    def violations(self) -> list[str]:
        """Every limit exceeded, as messages (empty: none)."""
        out = []
        for name, v in (("torque", self.torque), ("joint speed", self.joint_speed),
                        ("EE linear speed", self.ee_linear), ("EE angular speed", self.ee_angular)):
            if v > 1.0:
                out.append(f"{name} at {v:.3f} of its limit")
        if self.range_margin < 0.0:
            out.append(f"joint range exceeded by {-self.range_margin:.4f} rad")
        for name, v in (("obstacle", self.min_obstacle_exact), ("human", self.min_human_exact),
                        ("self", self.min_self_exact)):
            if v < 0.0:
                out.append(f"{name} penetration {v:.4f} m")
        for name, v in (("obstacle", self.min_obstacle), ("human", self.min_human), ("self", self.min_self)):
            if v < 0.0 and not any(m.startswith(f"{name} penetration") for m in out):
                # the bound went below 0 but coal at that tick did not: cannot happen with
                # the refresh rule (a negative bound is always recomputed), kept as a guard
                out.append(f"{name} distance bound {v:.4f} m")
        return out

    def assert_safe(self, label: str = "") -> None:
        bad = self.violations()
        assert not bad, f"{label}: " + "; ".join(bad) if label else "; ".join(bad)


class SafetyMonitor:
    """The Panda's limits (Pinocchio, from the URDF) and collision geometry (coal).

    Args:
        v_max, omega_max: the end-effector speed limits (a configuration value, not in the
            URDF), m/s and rad/s.
        abs_tol, rel_tol: how far a pair's bound may fall below its last coal distance
            before it is recomputed (see the module docstring).
    """

    def __init__(self, v_max: float = 1.7, omega_max: float = 2.5, abs_tol: float = 2e-3, rel_tol: float = 0.1):
        ref = reference_dsm.ReferenceDSM(exact_capsules=True)
        # 1e-8 instead of 1e-12: GJK sometimes fails outright at 1e-12 on long runs, and
        # 1e-8 m is immaterial to a penetration check
        ref.req.gjk_tolerance = 1e-8
        self.ref = ref
        model = ref.model
        self.model = model
        self.data = model.createData()
        self.q_min, self.q_max = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
        self.dq_max, self.tau_max = model.velocityLimit.copy(), model.effortLimit.copy()
        self.ee = ref.ee
        self.v_max, self.omega_max = v_max, omega_max
        self.abs_tol, self.rel_tol = abs_tol, rel_tol
        self.levers = np.array([self._shape_levers(s) for s in ref.shapes])  # (S, nq)

    def _shape_levers(self, shape) -> np.ndarray:
        """(nq,) r_j of one robot shape: ‖ṗ‖ ≤ Σ_j r_j |q̇_j| for every point p of it."""
        model = self.model
        r = np.zeros(model.nq)
        reach = max(np.linalg.norm(shape.p0), np.linalg.norm(shape.p1)) + shape.radius
        j = shape.joint
        while j > 0:
            joint = model.joints[j]
            kind = joint.shortname()
            if kind.startswith("JointModelP"):
                r[joint.idx_q] = 1.0
                reach += max(abs(model.lowerPositionLimit[joint.idx_q]), abs(model.upperPositionLimit[joint.idx_q]))
            elif kind.startswith("JointModelR"):
                r[joint.idx_q] = reach
            else:
                raise ValueError(f"joint {model.names[j]}: kind {kind} not supported")
            reach += np.linalg.norm(model.jointPlacements[j].translation)
            j = model.parents[j]
        return r

    # -- limits ----------------------------------------------------------------------------

    def _limits(self, q, dq, tau) -> tuple[np.ndarray, float, dict]:
        model, data = self.model, self.data
        lin = np.empty(len(q))
        ang = np.empty(len(q))
        for k in range(len(q)):
            pin.forwardKinematics(model, data, q[k], dq[k])
            v = pin.getFrameVelocity(model, data, self.ee, pin.LOCAL_WORLD_ALIGNED)
            lin[k], ang[k] = np.linalg.norm(v.linear), np.linalg.norm(v.angular)
        series = {
            "torque": np.max(np.abs(tau) / self.tau_max, axis=1),
            "joint_speed": np.max(np.abs(dq) / self.dq_max, axis=1),
            "ee_linear": lin / self.v_max,
            "ee_angular": ang / self.omega_max,
        }
        ratios = np.array([series[k].max() for k in ("torque", "joint_speed", "ee_linear", "ee_angular")])
        margin = np.minimum(q - self.q_min, self.q_max - q).min(axis=1)
        ticks = {k: int(np.argmax(v)) for k, v in series.items()}
        return ratios, float(margin.min()), ticks

    # -- distances -------------------------------------------------------------------------

    def _capsule_transforms(self, q) -> list:
        model, data, ref = self.model, self.data, self.ref
        pin.forwardKinematics(model, data, q)
        out = []
        for sh, (_, local) in zip(ref.shapes, ref.capsules):
            m = data.oMi[sh.joint] * local
            out.append(coal.Transform3s(m.rotation, m.translation))
        return out

    def _distances(self, q, obstacles_at) -> dict:
        """Per class, the lower bound on the smallest distance at every tick, pair by pair:
        each pair looks ahead ``WINDOW`` ticks at a time for the first tick where its bound
        has fallen too far, and is recomputed with coal there."""
        ref = self.ref
        n_ticks = len(q)
        first = list(obstacles_at(0))
        kinds = [ob["kind"] for ob in first]
        controls = np.empty((n_ticks, len(first), _CTRL))
        if first:
            controls[0] = [_control(ob) for ob in first]
        previous = first
        for k in range(1, n_ticks):
            obs = obstacles_at(k)
            if obs is previous:
                controls[k] = controls[k - 1]
                continue
            assert len(obs) == len(first), "the monitored scene must keep its obstacles"
            if obs:
                controls[k] = [_control(ob) for ob in obs]
            previous = obs
        moving = [bool((controls[:, o] != controls[0, o]).any()) for o in range(len(first))]
        static_coal = {o: reference_dsm.obstacle_to_coal(ob) for o, ob in enumerate(first) if not moving[o]}
        for o, ob in enumerate(first):
            if moving[o] and kinds[o] == "box":
                raise NotImplementedError("moving boxes are not monitored")

        tf_cache: dict[int, list] = {}

        def tfs(k):
            if k not in tf_cache:
                tf_cache[k] = self._capsule_transforms(q[k])
            return tf_cache[k]

        calls = 0

        def exact(pair, k):
            nonlocal calls
            calls += 1
            t = tfs(k)
            if pair[0] == "self":
                a, b = pair[1], pair[2]
                return ref.signed_distance(ref.capsules[a][0], t[a], ref.capsules[b][0], t[b])
            s, o = pair[1], pair[2]
            shape, tf = static_coal[o] if o in static_coal else _coal_of(kinds[o], controls[k, o])
            return ref.signed_distance(ref.capsules[s][0], t[s], shape, tf)

        pairs = [("obstacle", s, o) for o, ob in enumerate(first) for s, sh in enumerate(ref.shapes)
                 if sh.link not in frozenset(ob.get("exempt", ()))]
        pairs += [("self", a, b) for a, b in ref.self_pairs]
        bounds = {name: np.full(n_ticks, np.inf) for name in ("obstacles", "humans", "self")}
        for pair in pairs:
            if pair[0] == "self":
                lever, o, out = self.levers[pair[1]] + self.levers[pair[2]], None, bounds["self"]
            else:
                o = pair[2]
                lever = self.levers[pair[1]]
                out = bounds["humans" if first[o].get("group", "obstacles") == "humans" else "obstacles"]
            r, d_r = 0, exact(pair, 0)
            start, window = 1, 8
            out[0] = min(out[0], d_r)
            while start < n_ticks:
                # the look-ahead grows while the bound holds, restarts small after a refresh
                end = min(n_ticks, start + window)
                travel = np.abs(q[start:end] - q[r]) @ lever
                if o is not None and moving[o]:
                    travel += _displacement(controls[start:end, o], controls[r, o], kinds[o])
                bound = d_r - travel
                bad = ~(travel <= max(self.abs_tol, self.rel_tol * max(d_r, 0.0))) | (bound < 0.0)
                i = int(np.argmax(bad)) if bad.any() else end - start
                np.minimum(out[start:start + i], bound[:i], out=out[start:start + i])
                if i == end - start:
                    start, window = end, min(2 * window, WINDOW)
                    continue
                window = 8
                r = start + i
                d_r = exact(pair, r)
                out[r] = min(out[r], d_r)
                start = r + 1
        return {"bounds": bounds, "calls": calls}

    def exact_min(self, q, obstacles: list, group: str | None) -> float:
        """Coal's smallest distance at one configuration (group None: the self pairs)."""
        ref = self.ref
        tfs = self._capsule_transforms(q)
        if group is None:
            return min((ref.signed_distance(ref.capsules[a][0], tfs[a], ref.capsules[b][0], tfs[b])
                        for a, b in ref.self_pairs), default=math.inf)
        best = math.inf
        for ob in obstacles:
            if ob.get("group", "obstacles") != group:
                continue
            shape, tf = reference_dsm.obstacle_to_coal(ob)
            for s, sh in enumerate(ref.shapes):
                if sh.link not in ob.get("exempt", ()):
                    best = min(best, ref.signed_distance(ref.capsules[s][0], tfs[s], shape, tf))
        return best

    # -- the run ---------------------------------------------------------------------------

    def check(self, q, dq, tau, obstacles=()) -> Report:
        """Judge a run: ``q``, ``dq``, ``tau`` (N, nq) the true state and commanded torque
        at every tick; ``obstacles`` a list of obstacle dicts (static scene) or a callable
        ``k -> list`` giving the scene at tick k (same obstacles, in the same order; return
        the same list object while nothing moves)."""
        q, dq, tau = (np.asarray(a, float) for a in (q, dq, tau))
        obstacles_at = obstacles if callable(obstacles) else (lambda k, _o=list(obstacles): _o)
        ratios, margin, ticks = self._limits(q, dq, tau)
        dist = self._distances(q, obstacles_at)
        self.last_bounds = dist["bounds"]  # per tick, for the monitor's own tests
        report = Report(len(q), *ratios.tolist(), margin,
                        float(dist["bounds"]["obstacles"].min()), float(dist["bounds"]["humans"].min()),
                        float(dist["bounds"]["self"].min()), coal_calls=dist["calls"], worst_ticks=ticks)
        for name, group, attr in (("obstacles", "obstacles", "min_obstacle_exact"), ("humans", "humans", "min_human_exact"),
                                  ("self", None, "min_self_exact")):
            b = dist["bounds"][name]
            if np.isfinite(b.min()):
                k = int(np.argmin(b))
                ticks[f"min_{name}"] = k
                setattr(report, attr, self.exact_min(q[k], obstacles_at(k), group))
        return report


def scenario_obstacles(scenario, n_ticks: int, dt: float = 1e-3):
    """``k -> obstacle dicts`` of a scenario's scene at tick k, moved as ``erg.sim`` moves it
    (scripted obstacles by ``scene.update``, people by ``scene.update_human``); the same list
    object is returned while nothing moves."""
    scene, ids = scenario.build_scene()
    moving = [(oid, ob) for oid, ob in zip(ids, scenario.obstacles) if ob.motion is not None]
    people = list(zip(scene.human_ids, scenario.humans))
    static = scene.obstacles()
    if not moving and not people:
        return lambda k: static

    def at(k: int):
        t = k * dt
        for oid, ob in moving:
            args = ob.scene_args(t)
            scene.update(oid, **{name: args[name] for name in ob.motion.values})
        for hid, person in people:
            scene.update_human(hid, person.keypoints_at(t))
        return scene.obstacles()

    return at
