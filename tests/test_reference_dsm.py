"""Tests of the pure-Python DSM reference itself (no erg._core needed)."""

import importlib.util
import math
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

import reference_dsm as R


def _load_benchmark():
    try:
        import erg.benchmark as bm
        return bm
    except Exception:  # erg/__init__.py may need the Rust core, which may not be built yet
        path = Path(__file__).resolve().parent.parent / "python" / "erg" / "benchmark.py"
        spec = importlib.util.spec_from_file_location("_erg_benchmark", path)
        bm = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(bm)
        return bm


bm = _load_benchmark()

TOL = 1e-6     # GJK/EPA-based pairs (cylinders); analytic pairs are exact to ~1e-12


@pytest.fixture(scope="module")
def ref():
    return R.default_reference()


def _tf(p):
    return coal.Transform3s(np.eye(3), np.asarray(p, dtype=float))


def _sd(s1, t1, s2, t2):
    req = R.make_distance_request()
    return coal.distance(s1, t1, s2, t2, req, coal.DistanceResult())


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _point_segment(p, a, b):
    ab = b - a
    s = np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + s * ab))


# ---------------------------------------------------------------------------------------------
# coal conventions
# ---------------------------------------------------------------------------------------------

def test_coal_halfspace_is_solid_below_plane():
    n, d, r = _unit([0.3, -0.5, 0.8]), 0.4, 0.1
    hs = coal.Halfspace(n, d)
    for s in (2.0, 0.7, 0.45, 0.4, 0.3, -0.2):      # signed offset of the centre along n
        c = n * s + np.cross(n, [1.0, 0.0, 0.0]) * 0.3
        assert _sd(coal.Sphere(r), _tf(c), hs, coal.Transform3s()) == pytest.approx(
            (n @ c - d) - r, abs=1e-9)


def test_wall_forbidden_side_matches_design(rng):
    # forbidden side normal·p > offset; allowed side distance = offset − normal·c − r
    for _ in range(20):
        n, d, r = _unit(rng.normal(size=3)), rng.uniform(-1, 1), rng.uniform(0.01, 0.3)
        shape, tf = R.obstacle_to_coal({"kind": "wall", "normal": tuple(n), "offset": d})
        c = rng.uniform(-2, 2, size=3)
        assert _sd(coal.Sphere(r), _tf(c), shape, tf) == pytest.approx(d - n @ c - r, abs=1e-9)
    # a non-unit normal describes the same wall
    shape, tf = R.obstacle_to_coal({"kind": "wall", "normal": (0.0, 0.0, -2.0), "offset": 0.0})
    assert _sd(coal.Sphere(0.1), _tf([0, 0, 0.5]), shape, tf) == pytest.approx(0.4, abs=1e-12)


def test_coal_capsule_length_is_full_length():
    cap = coal.Capsule(0.1, 1.0)
    assert cap.halfLength == pytest.approx(0.5)
    # sphere on the axis above the top: 2.0 − (0.5 + 0.1) − 0.1
    assert _sd(coal.Sphere(0.1), _tf([0, 0, 2.0]), cap, coal.Transform3s()) == pytest.approx(1.3)
    assert coal.Cylinder(0.1, 1.0).halfLength == pytest.approx(0.5)
    assert np.allclose(coal.Box(1.0, 2.0, 3.0).halfSide, [0.5, 1.0, 1.5])


def test_sphere_vs_capsule_closed_form(rng):
    for _ in range(200):
        p0, p1 = rng.uniform(-0.5, 0.5, size=3), rng.uniform(-0.5, 0.5, size=3)
        rc, rs = rng.uniform(0.02, 0.2), rng.uniform(0.02, 0.2)
        c = rng.uniform(-1, 1, size=3)
        shape, tf = R.obstacle_to_coal({"kind": "capsule", "p0": p0, "p1": p1, "radius": rc})
        expected = _point_segment(c, p0, p1) - rc - rs
        if _point_segment(c, p0, p1) < 1e-3:
            continue                                   # centre on the axis: normal undefined
        assert _sd(coal.Sphere(rs), _tf(c), shape, tf) == pytest.approx(expected, abs=1e-9)


def _cylinder_frame(p0, p1):
    z = _unit(p1 - p0)
    x = _unit(np.cross(z, [0.3, 0.7, 0.1]))
    return x, np.cross(z, x), z


@pytest.mark.parametrize("region", ["side", "cap", "rim"])
def test_sphere_vs_finite_cylinder_closed_form(ref, region, rng):
    for _ in range(100):
        p0 = rng.uniform(-0.5, 0.5, size=3)
        p1 = p0 + _unit(rng.normal(size=3)) * rng.uniform(0.2, 1.0)
        # r < h and r < R_c − r, so a penetrating sphere leaves through the face it is near
        R_c, r = rng.uniform(0.1, 0.2), rng.uniform(0.02, 0.05)
        h = 0.5 * np.linalg.norm(p1 - p0)
        x, _, z = _cylinder_frame(p0, p1)
        mid = 0.5 * (p0 + p1)
        if region == "side":      # axial coordinate within the caps, outside radially
            a, rho = rng.uniform(-(h - r), h - r), R_c + rng.uniform(-0.5 * r, 0.5)
            expected = rho - R_c - r
        elif region == "cap":     # beyond a cap, within the radius
            a = np.sign(rng.normal()) * (h + rng.uniform(-0.5 * r, 0.5))
            rho = rng.uniform(0, R_c - r)
            expected = abs(a) - h - r
        else:                     # beyond the rim: distance to the circle edge
            a = np.sign(rng.normal()) * (h + rng.uniform(0.01, 0.5))
            rho = R_c + rng.uniform(0.01, 0.5)
            expected = math.hypot(abs(a) - h, rho - R_c) - r
        c = mid + a * z + rho * x
        shape, tf = R.obstacle_to_coal({"kind": "cylinder", "p0": p0, "p1": p1, "radius": R_c})
        sphere = coal.Sphere(r)
        assert ref.signed_distance(sphere, _tf(c), shape, tf) == pytest.approx(expected, abs=TOL)
        assert ref.signed_distance(shape, tf, sphere, _tf(c)) == pytest.approx(expected, abs=TOL)
        raw = _sd(sphere, _tf(c), shape, tf)
        if expected > 0 or region == "side":
            assert raw == pytest.approx(expected, abs=TOL)     # coal alone is right here
        else:
            assert raw <= expected + TOL                       # coal bug: too deep, never less


def test_coal_sphere_cylinder_cap_penetration_bug(ref):
    """Documents why ReferenceDSM.signed_distance fixes sphere–cylinder penetration."""
    cyl, s = coal.Cylinder(0.15, 1.0), coal.Sphere(0.04)
    tf = _tf([0.02, 0.0, 0.49])                                  # 1 cm inside the top cap
    assert _sd(s, tf, cyl, coal.Transform3s()) == pytest.approx(-(0.15 + 0.04 - 0.02))
    assert ref.signed_distance(s, tf, cyl, coal.Transform3s()) == pytest.approx(-0.05, abs=TOL)


def test_sphere_vs_box_closed_form(rng):
    axis = _unit([1.0, 2.0, 0.5])
    rot = pin.AngleAxis(0.7, axis).matrix()
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, [0.2, -0.1, 0.3]
    he = np.array([0.1, 0.2, 0.3])
    shape, tf = R.obstacle_to_coal({"kind": "box", "pose": pose.tolist(), "half_extents": he})
    for _ in range(200):
        local = rng.uniform(-1, 1, size=3) * (he + 0.3)
        r = 0.05
        outside = np.maximum(np.abs(local) - he, 0.0)
        if np.any(outside > 0):
            expected = np.linalg.norm(outside) - r
        else:                                           # centre inside: leave by the nearest face
            expected = -np.min(he - np.abs(local)) - r
        c = pose[:3, :3] @ local + pose[:3, 3]
        assert _sd(coal.Sphere(r), _tf(c), shape, tf) == pytest.approx(expected, abs=TOL)


def test_signed_distance_is_negative_when_penetrating():
    s = coal.Sphere(0.1)
    assert _sd(s, _tf([0, 0, 0]), s, _tf([0, 0, 0.15])) == pytest.approx(-0.05)
    shape, tf = R.obstacle_to_coal({"kind": "cylinder", "p0": (0, 0, -0.5), "p1": (0, 0, 0.5),
                                    "radius": 0.1})
    assert _sd(s, _tf([0.15, 0, 0]), shape, tf) == pytest.approx(-0.05, abs=TOL)


# ---------------------------------------------------------------------------------------------
# robot model and shapes
# ---------------------------------------------------------------------------------------------

def test_panda_model(ref):
    m = ref.model
    assert m.nq == m.nv == 7
    assert list(m.names)[1:] == [f"panda_joint{i}" for i in range(1, 8)]
    assert np.allclose(ref.tau_max, [87, 87, 87, 87, 12, 12, 12])
    assert np.allclose(ref.dq_max, [2.175] * 4 + [2.61] * 3)
    assert m.frames[ref.ee].name == "panda_hand_tcp"


def test_robot_shapes_are_capsules(ref):
    names = [s.name for s in ref.shapes]
    assert names == ["panda_link0", "panda_link1", "panda_link2", "panda_link3", "panda_link4",
                     "panda_link5[0]", "panda_link5[1]", "panda_link6", "panda_link7[0]",
                     "panda_link7[1]", "panda_hand", "panda_leftfinger", "panda_rightfinger"]
    used = sorted(p for s in ref.shapes for p in s.pieces)
    assert used == list(range(len(ref.geom_model.geometryObjects)))
    # locked hand and fingers ride on joint 7
    assert {s.joint for s in ref.shapes if s.link in ("panda_hand", "panda_leftfinger",
                                                      "panda_rightfinger")} == {7}


def test_union_of_pieces_equals_capsule_distance(ref, rng):
    """min over the 3 coal pieces == distance to one coal.Capsule through the end spheres."""
    probe = coal.Sphere(0.05)
    for _ in range(5):
        q = rng.uniform(ref.model.lowerPositionLimit, ref.model.upperPositionLimit)
        tfs = ref.piece_transforms(q)
        for sh in ref.shapes:
            oMi = ref.data.oMi[sh.joint]
            a, b = oMi.act(sh.p0), oMi.act(sh.p1)
            cap, ctf = R.obstacle_to_coal({"kind": "capsule", "p0": a, "p1": b,
                                           "radius": sh.radius})
            centre = 0.5 * (a + b) + _unit(rng.normal(size=3)) * rng.uniform(0.2, 0.6)
            ob = R._Obstacle(0, "probe", "obstacles", probe, _tf(centre), 0.0)
            d_union = ref.shape_obstacle_distance(sh, tfs, ob)
            d_cap = _sd(probe, _tf(centre), cap, ctf)
            assert d_union > 0
            assert d_union == pytest.approx(d_cap, abs=TOL + sh.misalignment)
    mis = {s.name: s.misalignment for s in ref.shapes if s.misalignment > 1e-9}
    assert set(mis) == {"panda_hand", "panda_link7[1]"} and max(mis.values()) < 1e-4


def test_self_pairs_exclude_adjacent_and_srdf(ref):
    m = ref.model
    disabled = R.srdf_disabled_pairs(R.panda_paths()[1])
    for a, b in ref.self_pairs:
        ja, jb = ref.shapes[a].joint, ref.shapes[b].joint
        assert ja != jb
        assert m.parents[ja] != jb and m.parents[jb] != ja
        assert frozenset((ref.shapes[a].link, ref.shapes[b].link)) not in disabled
    names = {(ref.shapes[a].name, ref.shapes[b].name) for a, b in ref.self_pairs}
    far = ["panda_link5[0]", "panda_link5[1]", "panda_link6", "panda_link7[0]",
           "panda_link7[1]", "panda_hand", "panda_leftfinger", "panda_rightfinger"]
    expected = {(base, o) for base in ("panda_link0", "panda_link1", "panda_link2") for o in far}
    expected |= {(a, f) for a in ("panda_link5[0]", "panda_link5[1]")
                 for f in ("panda_leftfinger", "panda_rightfinger")}
    assert names == expected and len(ref.self_pairs) == 28


# ---------------------------------------------------------------------------------------------
# the prediction
# ---------------------------------------------------------------------------------------------

def test_equilibrium_stays_put(ref, rng):
    cfg = R.default_cfg()
    for q in (np.array(bm.Q_START), rng.uniform(ref.model.lowerPositionLimit, ref.model.upperPositionLimit)):
        t, Q, DQ, TAU = ref.rollout(q, np.zeros(7), q, cfg.gains.kp, cfg.gains.kd, 0.5, 1e-3)
        assert len(t) == 501 and t[-1] == pytest.approx(0.5)
        assert np.max(np.abs(Q - q)) < 1e-9
        assert np.max(np.abs(DQ)) < 1e-9


def test_rollout_matches_independent_integration(ref, rng):
    """Same symplectic Euler, with q̈ from M (CRBA) and nle (RNEA) instead of ABA."""
    m = ref.model
    m_data = m.createData()
    cfg = R.default_cfg()
    kp, kd = cfg.gains.kp, cfg.gains.kd
    q0 = np.array(bm.Q_START)
    dq0 = rng.uniform(-0.5, 0.5, size=7)
    q_v = np.clip(q0 + 0.2, ref.q_min, ref.q_max)
    _, Q, DQ, TAU = ref.rollout(q0, dq0, q_v, kp, kd, 0.2, 1e-3)
    q, dq = q0.copy(), dq0.copy()
    for k in range(len(Q)):
        g = pin.rnea(m, m_data, q, np.zeros(7), np.zeros(7))
        tau = kp * (q_v - q) - kd * dq + g
        assert np.allclose(Q[k], q, atol=1e-9) and np.allclose(DQ[k], dq, atol=1e-9)
        assert np.allclose(TAU[k], tau, atol=1e-7)
        M = pin.crba(m, m_data, q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.rnea(m, m_data, q, dq, np.zeros(7))
        dq = dq + 1e-3 * np.linalg.solve(M, tau - nle)
        q = q + 1e-3 * dq


def test_energy_non_increasing(ref):
    cfg = R.default_cfg()
    kp, kd = cfg.gains.kp, cfg.gains.kd
    q0 = np.array(bm.Q_START)
    q_v = np.clip(q0 + 0.1, ref.q_min, ref.q_max)
    t, Q, DQ, _ = ref.rollout(q0, np.zeros(7), q_v, kp, kd, 0.5, 1e-3)
    E = np.array([ref.energy(Q[k], DQ[k], q_v, kp) for k in range(len(t))])
    # continuous time: dE/dt = −dqᵀ K_D dq ≤ 0; the Euler step adds O(dt²) per step
    dissipated = np.array([DQ[k] @ (kd * DQ[k]) for k in range(len(t))])
    steps = np.diff(E)
    assert np.all(steps <= 1e-6 * E[0])         # no step gains more than 1e-6 E0
    assert E[-1] < 0.05 * E[0]
    # the total loss is the dissipation integral, to the Euler error of the fast joints
    assert E[0] - E[-1] == pytest.approx(1e-3 * dissipated[1:].sum(), rel=0.2)


# ---------------------------------------------------------------------------------------------
# the benchmark scene and the margin
# ---------------------------------------------------------------------------------------------

def test_benchmark_data():
    assert len(bm.OBSTACLES) == 5 + 2 + 2 + 8
    assert sum(o["group"] == "humans" for o in bm.OBSTACLES) == 8
    walls = [o for o in bm.OBSTACLES if o["kind"] == "wall"]
    for w in walls:
        assert np.linalg.norm(w["normal"]) == pytest.approx(1.0)
    floor = [w for w in walls if w["normal"] == (0.0, 0.0, -1.0)]
    assert len(floor) == 1 and "panda_link0" in floor[0]["exempt"]
    assert bm.HORIZON == 0.5 and bm.DT == 1e-3


def test_benchmark_start_is_collision_free(ref):
    q, dq, q_v = bm.benchmark_state(ref.q_min, ref.q_max)
    assert np.all(dq == 0) and np.allclose(q_v, np.clip(q + 0.3, ref.q_min, ref.q_max))
    tfs = ref.piece_transforms(q)
    compiled = ref.compile_obstacles(bm.OBSTACLES)
    for s, ob in ref.obstacle_pairs(compiled):
        assert ref.shape_obstacle_distance(ref.shapes[s], tfs, ob) > 0, (ref.shapes[s].name,
                                                                         ob.name)
    for a, b in ref.self_pairs:
        assert ref.shape_shape_distance(ref.shapes[a], ref.shapes[b], tfs) > 0


def test_floor_exemption_is_needed_for_link1(ref, rng):
    """panda_link1's lower end sphere is centred on the floor plane for every q."""
    floor = ref.compile_obstacles([{"kind": "wall", "normal": (0, 0, -1), "offset": 0.0}])[0]
    for q in (np.array(bm.Q_START), rng.uniform(ref.model.lowerPositionLimit, ref.model.upperPositionLimit)):
        tfs = ref.piece_transforms(q)
        sh = next(s for s in ref.shapes if s.link == "panda_link1")
        assert ref.shape_obstacle_distance(sh, tfs, floor) == pytest.approx(-0.09, abs=1e-9)


def _short_cfg(**humans):
    cfg = R.default_cfg()
    cfg.prediction.horizon = 0.05
    for k, v in humans.items():
        setattr(cfg.humans, k, v)
    return cfg


def test_reference_dsm_structure(ref):
    q, dq, q_v = bm.benchmark_state(ref.q_min, ref.q_max)
    out = R.reference_dsm(q, dq, q_v, bm.OBSTACLES, _short_cfg())
    assert tuple(out["classes"]) == R.CLASS_NAMES
    assert out["delta"] == max(0.0, min(out["classes"].values()))
    assert out["t"].shape == (51,) and out["q"].shape == out["dq"].shape == out["tau"].shape
    assert out["q"].shape == (51, 7)
    lim = out["limiting_class"]
    assert out["classes"][lim] == min(out["classes"].values())
    if lim != "terminal":
        k = out["limiting_sample"]
        assert out["margins"][lim][k] == out["margins"][lim].min()
    # empty scene: obstacle classes absent
    empty = R.reference_dsm(q, dq, q_v, [], _short_cfg())
    assert empty["classes"]["obstacles"] == math.inf and empty["classes"]["humans"] == math.inf
    for c in ("torque", "joint_position", "self_collision", "terminal"):
        assert empty["classes"][c] == out["classes"][c]


def test_reference_dsm_dict_config(ref):
    cfg = R.default_cfg()
    as_dict = {k: dict(vars(v)) for k, v in vars(cfg).items()}
    as_dict["prediction"]["horizon"] = 0.02
    cfg.prediction.horizon = 0.02
    q, dq, q_v = bm.benchmark_state(ref.q_min, ref.q_max)
    a = R.reference_dsm(q, dq, q_v, bm.OBSTACLES, cfg)
    b = R.reference_dsm(q, dq, q_v, bm.OBSTACLES, as_dict)
    assert a["classes"] == b["classes"]


def test_human_approach_speed_shrinks_margin(ref):
    q = np.array(bm.Q_START)
    humans = [o for o in bm.OBSTACLES if o["group"] == "humans"]
    still = R.reference_dsm(q, np.zeros(7), q, humans, _short_cfg(approach_speed=0.0))
    moving = R.reference_dsm(q, np.zeros(7), q, humans, _short_cfg(approach_speed=1.6))
    t = still["t"]
    assert np.allclose(moving["margins"]["humans"], still["margins"]["humans"] - 1.6 * t)
    kappa = R.default_cfg().humans.kappa
    assert moving["classes"]["humans"] == pytest.approx(
        kappa * np.min(still["margins"]["humans"] - 1.6 * t))
    assert moving["limiting_sample"] is not None


def test_equilibrium_margins_are_static_distances(ref):
    """At rest at q_v = q every sample is the same: the margin is the static one."""
    q = np.array(bm.Q_START)
    cfg = _short_cfg()
    out = R.reference_dsm(q, np.zeros(7), q, bm.OBSTACLES, cfg)
    tfs = ref.piece_transforms(q)
    compiled = ref.compile_obstacles([o for o in bm.OBSTACLES if o["group"] == "obstacles"])
    d = min(ref.shape_obstacle_distance(ref.shapes[s], tfs, ob)
            for s, ob in ref.obstacle_pairs(compiled))
    assert out["classes"]["obstacles"] == pytest.approx(
        cfg.obstacles.kappa * (d - cfg.obstacles.delta), abs=1e-9)
    assert out["classes"]["terminal"] == pytest.approx(cfg.terminal.kappa
                                                       * cfg.terminal.energy_max, abs=1e-9)
    assert out["classes"]["joint_speed"] == pytest.approx(
        cfg.joint_speed.kappa * (min(ref.dq_max) - cfg.joint_speed.delta), abs=1e-6)


def test_sphere_vs_cylinder_everywhere(ref, rng):
    """Random sphere positions around/inside a cylinder, both argument orders, vs closed form."""
    R_c, h = 0.15, 0.5
    cyl = coal.Cylinder(R_c, 2 * h)
    rot = pin.AngleAxis(0.9, _unit([0.2, -1.0, 0.4])).matrix()
    origin = np.array([0.3, -0.2, 0.5])
    tf_c = coal.Transform3s(rot, origin)
    for _ in range(2000):
        r = rng.uniform(0.02, 0.1)
        local = rng.uniform(-1, 1, size=3) * np.array([R_c + 0.15, R_c + 0.15, h + 0.15])
        rho, a = math.hypot(local[0], local[1]), abs(local[2])
        if rho <= R_c and a <= h:
            expected = -(min(h - a, R_c - rho) + r)
        else:
            expected = math.hypot(max(rho - R_c, 0.0), max(a - h, 0.0)) - r
        tf_s = _tf(rot @ local + origin)
        s = coal.Sphere(r)
        assert ref.signed_distance(s, tf_s, cyl, tf_c) == pytest.approx(expected, abs=1e-9)
        assert ref.signed_distance(cyl, tf_c, s, tf_s) == pytest.approx(expected, abs=1e-9)
