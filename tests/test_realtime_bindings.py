"""The binding layer under real loop conditions: foreign buffers, wrong types and ids,
threads, and no Rust allocation on the real-time path.

Every call here must either work or raise TypeError / ValueError / KeyError: never a
``pyo3_runtime.PanicException`` (which ``except Exception`` does not catch), never
"Already borrowed", never OverflowError or AttributeError.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import erg
from erg import _core, benchmark, scenes

ROBOT = erg.panda()
SCENE, IDS = scenes.benchmark_scene()
PERSON = SCENE.human_ids[0]
KEYPOINTS = np.array(erg.Human.from_benchmark().keypoints)
Q, DQ, Q_V = (np.array(x) for x in benchmark.benchmark_state(ROBOT.q_min, ROBOT.q_max))
CFG = erg.Config(prediction={"horizon": 0.1})
DSM = erg.DynamicSafetyMargin(ROBOT, SCENE, CFG)
ZETA = np.array([getattr(CFG, name).zeta for name in _core.PAIR_CLASSES])
ALLOWED = (TypeError, ValueError, KeyError)
FAST = settings(max_examples=40, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# ---- foreign buffers ---------------------------------------------------------------


def misaligned(x, offset=4):
    """``x``'s values in a buffer ``offset`` bytes off float64 alignment (a packet)."""
    raw = bytearray(offset + 8 * x.size)
    a = np.ndarray(x.shape, np.float64, buffer=raw, offset=offset)
    a[...] = x
    return a


def byteswapped(x):
    return x.astype(">f8")


def readonly(x):
    a = x.copy()
    a.flags.writeable = False
    return a


def strided(x):
    a = np.zeros(x.shape + (2,))
    a[..., 0] = x
    return a[..., 0]


def fortran(x):
    return np.asfortranarray(x)


def reversed_view(x):
    return x[::-1].copy()[::-1]


def frombuffer_packet(x, offset=4):
    """``np.frombuffer(packet, offset=4)``, the issue's case: read-only and misaligned."""
    packet = bytes(offset) + x.astype("<f8").tobytes()
    return np.frombuffer(packet, offset=offset).reshape(x.shape)


LAYOUTS = {
    "misaligned": misaligned,
    "misaligned_1": lambda x: misaligned(x, 1),
    "byteswapped": byteswapped,
    "readonly": readonly,
    "strided": strided,
    "fortran": fortran,
    "reversed": reversed_view,
    "packet": frombuffer_packet,
    "list": lambda x: x.tolist(),
    "float32_exact": lambda x: x.astype(np.float32),  # values below are float32-exact
}


def exact(x):
    """``x`` rounded to float32 values, so every layout holds the same numbers."""
    return np.asarray(x, np.float32).astype(np.float64)


def test_layouts_are_what_they_claim():
    x = exact(np.arange(12.0).reshape(3, 4) / 8)
    assert not misaligned(x).flags.aligned and not frombuffer_packet(x).flags.aligned
    assert not frombuffer_packet(x).flags.writeable and not readonly(x).flags.writeable
    assert not byteswapped(x).dtype.isnative
    assert not strided(x).flags.c_contiguous and not fortran(x).flags.c_contiguous
    assert not reversed_view(x[0]).flags.c_contiguous
    for make in LAYOUTS.values():
        np.testing.assert_array_equal(np.asarray(make(x), np.float64), x)


def robot_calls(q, dq, third):
    """Every Robot method that takes arrays, as (name, call)."""
    return [
        ("gravity", lambda f: ROBOT.gravity(f(q))),
        ("rnea", lambda f: ROBOT.rnea(f(q), f(dq), f(third))),
        ("nonlinear_effects", lambda f: ROBOT.nonlinear_effects(f(q), f(dq))),
        ("mass_matrix", lambda f: ROBOT.mass_matrix(f(q))),
        ("forward_dynamics", lambda f: ROBOT.forward_dynamics(f(q), f(dq), f(third))),
        ("frame_placement", lambda f: ROBOT.frame_placement(f(q))),
        ("frame_jacobian", lambda f: ROBOT.frame_jacobian(f(q))),
        ("with_payload", lambda f: ROBOT.with_payload(1.0, f(q[:3] / 16), f(np.diag([1 / 64, 1 / 32, 1 / 32]))).gravity(q)),
        ("distances", lambda f: ROBOT.distances(f(q), SCENE)["distance"]),
        ("near_pairs", lambda f: ROBOT.near_pairs(f(q), SCENE, f(exact(ZETA)))[1]),
        ("min_distance", lambda f: ROBOT.min_distance(f(q), SCENE)),
        ("min_self_distance", lambda f: ROBOT.min_self_distance(f(q))),
        ("dsm_evaluate", lambda f: DSM.evaluate(f(q), f(dq), f(third))),
        ("dsm_predict", lambda f: DSM.predict(f(q), f(dq), f(third))[1]),
    ]


joint_values = st.lists(st.integers(-16, 16), min_size=7, max_size=7).map(lambda v: np.array(v) / 8.0)


@FAST
@given(q=joint_values, dq=joint_values, layout=st.sampled_from(sorted(LAYOUTS)))
def test_foreign_buffers_give_the_plain_result(q, dq, layout):
    """Any layout of the same numbers gives bit-identical results to a plain array."""
    q = np.clip(Q + q, ROBOT.q_min, ROBOT.q_max)
    dq = dq / 4
    third = np.clip(q + 0.05, ROBOT.q_min, ROBOT.q_max)
    q, dq, third = exact(q), exact(dq), exact(third)
    make = LAYOUTS[layout]
    for name, call in robot_calls(q, dq, third):
        expected = call(np.array)
        got = call(make)
        np.testing.assert_array_equal(got, expected, err_msg=f"{name}, {layout}")


@pytest.mark.parametrize("name", [n for n, _ in robot_calls(Q, DQ, Q_V)])
def test_issue_buffers_regression(name):
    """The two buffers of the report: a packet read at offset 4, a bytearray at offset 1."""
    q, dq, q_v = exact(Q), exact(DQ), exact(Q_V)
    call = dict(robot_calls(q, dq, q_v))[name]
    expected = call(np.array)
    np.testing.assert_array_equal(call(lambda x: frombuffer_packet(x, 4)), expected)
    np.testing.assert_array_equal(call(lambda x: misaligned(x, 1)), expected)
    # The issue's literal array: 7 float64 at offset 1 of a 57-byte bytearray.
    a = np.ndarray(7, np.float64, buffer=bytearray(57), offset=1)
    a[:] = q
    if name == "gravity":
        np.testing.assert_array_equal(ROBOT.gravity(a), ROBOT.gravity(q))


def scene_calls(scene):
    """Scene methods that take arrays, as (name, call) with f applied to each array."""
    center, p0, p1 = exact([0.4, 0.3, 0.75]), exact([0.5, -0.3, 0.1]), exact([0.5, -0.3, 0.9])
    pose = np.eye(4)
    pose[:3, 3] = exact([0.6, 0.0, 0.5])
    sphere = IDS[5]
    return [
        ("add_wall", lambda f: scene.add_wall(f(exact([0.0, 0.0, -1.0])), 0.0)),
        ("add_sphere", lambda f: scene.add_sphere(f(center), 0.125)),
        ("add_cylinder", lambda f: scene.add_cylinder(f(p0), f(p1), 0.125)),
        ("add_capsule", lambda f: scene.add_capsule(f(p0), f(p1), 0.125)),
        ("add_box", lambda f: scene.add_box(f(pose), f(exact([0.1, 0.2, 0.3])))),
        ("update", lambda f: scene.update(sphere, center=f(center))),
        ("update_human", lambda f: scene.update_human(PERSON, f(exact(KEYPOINTS + 0.125)))),
    ]


def scene_state(scene):
    out = []
    for o in scene.obstacles():
        out.append({k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v) for k, v in o.items()})
    return out


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_scene_takes_foreign_buffers(layout):
    a, b = SCENE.copy(), SCENE.copy()
    for (name, plain), (_, foreign) in zip(scene_calls(a), scene_calls(b)):
        assert plain(np.array) == foreign(LAYOUTS[layout]), name
    assert scene_state(a) == scene_state(b)


# ---- wrong types and out-of-range ids -----------------------------------------------

WEIRD = [None, "abc", b"xy", 2**63, 2**64, -1, -(2**70), 10**400, 1.5, float("nan"), float("inf"), object(),
         [1, 2], {}, (), np.int64(3), True, [[1.0] * 7], ["a"] * 7, np.zeros((7, 1)), np.zeros(0), 1j]


def call_is_clean(call):
    try:
        call()
    except ALLOWED:
        pass


@FAST
@given(bad=st.sampled_from(WEIRD), position=st.integers(0, 2))
def test_robot_methods_refuse_bad_arrays_cleanly(bad, position):
    for name, call in robot_calls(Q, DQ, Q_V):
        args = [Q, DQ, Q_V]
        args[position] = bad
        fs = iter(args)
        call_is_clean(lambda: call(lambda _x: next(fs, bad)))


@FAST
@given(bad=st.sampled_from(WEIRD))
def test_scene_methods_refuse_bad_input_cleanly(bad):
    scene = SCENE.copy()
    for call in [
        lambda: scene.add_wall(bad, 0.0),
        lambda: scene.add_wall([0, 0, 1], bad),
        lambda: scene.add_sphere([0, 0, 1], bad),
        lambda: scene.add_sphere([0, 0, 1], 0.1, speed=bad),
        lambda: scene.add_sphere([0, 0, 1], 0.1, exempt=bad),
        lambda: scene.add_cylinder(bad, [0, 0, 1], 0.1),
        lambda: scene.add_capsule([0, 0, 0], [0, 0, 1], bad),
        lambda: scene.add_box(bad, [0.1, 0.1, 0.1]),
        lambda: scene.add_human(bad),
        lambda: scene.update(bad, radius=0.1),
        lambda: scene.update(IDS[5], radius=bad),
        lambda: scene.update(IDS[5], center=bad),
        lambda: scene.update_human(bad, KEYPOINTS),
        lambda: scene.update_human(PERSON, bad),
        lambda: scene.remove(bad),
        lambda: scene.human_shapes(bad),
        lambda: ROBOT.with_payload(bad, [0, 0, 0]),
        lambda: ROBOT.frame_placement(Q, bad),
        lambda: erg.DynamicSafetyMargin(ROBOT, scene, bad),
        lambda: erg.DynamicSafetyMargin(bad, scene, CFG),
        lambda: erg.Governor(ROBOT, scene, bad),
    ]:
        before = scene_state(scene)
        try:
            call()
        except ALLOWED:
            assert scene_state(scene) == before  # a refused call changes nothing
    assert isinstance(bad in scene, bool)


@pytest.mark.parametrize("bad", [2**63, 2**64, -1, -(2**63) - 1])
def test_out_of_range_ids_regression(bad):
    scene = SCENE.copy()
    assert (bad in scene) is False
    for call in (scene.remove, scene.human_shapes, lambda i: scene.update(i, radius=0.1),
                 lambda i: scene.update_human(i, KEYPOINTS)):
        with pytest.raises(ValueError, match="unknown"):
            call(bad)


def test_wrong_types_regression():
    with pytest.raises(TypeError, match="erg.Human"):
        erg.Scene().add_human(5)
    with pytest.raises(TypeError, match="config must be an erg.Config"):
        erg.DynamicSafetyMargin(ROBOT, SCENE, "config")
    with pytest.raises(TypeError, match="config must be an erg.Config"):
        erg.Governor(ROBOT, SCENE, "config")
    with pytest.raises(TypeError, match="scene must be an erg.Scene"):
        erg.DynamicSafetyMargin(ROBOT, "scene", CFG)
    with pytest.raises(ValueError, match="kappa must be finite"):
        erg.Config(torque={"kappa": 10**400})
    with pytest.raises(ValueError, match="radius is out of the float range"):
        erg.Scene().add_sphere([0, 0, 0], 10**400)
    with pytest.raises(TypeError, match="radius must be a number"):
        erg.Scene().add_sphere([0, 0, 0], "big")
    with pytest.raises(TypeError):
        erg.Scene().remove(1.5)


# ---- one definition of the pair classes -------------------------------------------------


def test_pair_classes_agree():
    assert _core.PAIR_CLASSES == ("obstacles", "humans", "self_collision")
    from erg import navigation

    assert navigation.CLASS_NAMES is _core.PAIR_CLASSES
    d = ROBOT.distances(Q, SCENE)
    groups = {o["id"]: o["group"] for o in SCENE.obstacles()}
    self_code = _core.PAIR_CLASSES.index("self_collision")
    expected = [self_code if k == self_code else _core.PAIR_CLASSES.index(groups[o]) for k, o in zip(d["kind"], d["other"])]
    np.testing.assert_array_equal(d["kind"], expected)
    assert set(d["kind"]) == {0, 1, 2}
    big = np.full(3, np.inf)  # every pair is near: near_pairs lists them all, in order
    cls, dist, _, _ = ROBOT.near_pairs(Q, SCENE, big)
    np.testing.assert_array_equal(cls, d["kind"])
    np.testing.assert_array_equal(dist, d["distance"])


# ---- threads ----------------------------------------------------------------------------


def run_threads(*targets, seconds):
    """Runs the targets (each called as f(stop)) until `seconds` pass; returns the
    exceptions they raised."""
    stop = threading.Event()
    errors = []

    def wrap(f):
        try:
            f(stop)
        except BaseException as e:  # noqa: BLE001 - a PanicException is a BaseException
            errors.append(e)
            stop.set()

    threads = [threading.Thread(target=wrap, args=(f,)) for f in targets]
    for t in threads:
        t.start()
    time.sleep(seconds)
    stop.set()
    for t in threads:
        t.join(timeout=30)
        assert not t.is_alive(), "a thread hangs (deadlock?)"
    return errors


def test_perception_thread_beside_a_stepping_governor():
    """A perception thread moving the person and a sphere as fast as it can, beside a
    control thread stepping the governor: nothing refused, nothing fails, and every
    step's field and DSM saw the one scene the step copied."""
    scene, ids = scenes.benchmark_scene()
    person = scene.human_ids[0]
    gov = erg.Governor(ROBOT, scene, CFG)
    gov.reset(Q_V)
    gov.set_target(np.clip(Q_V + benchmark.QV_OFFSET, ROBOT.q_min, ROBOT.q_max))
    counts = {"updates": 0, "steps": 0, "checked": 0}
    step_times = []

    def perception(stop):
        k = 0
        while not stop.is_set():
            shift = 0.2 * np.sin(0.01 * k)
            scene.update_human(person, KEYPOINTS + [shift, 0.0, 0.0])
            scene.update(ids[5], radius=0.05 + 0.04 * (k % 2))
            k += 1
            counts["updates"] += 2

    def control(stop):
        while not stop.is_set():
            q_v = gov.q_v
            t0 = time.perf_counter()
            gov.step(Q, DQ, 1e-3)
            step_times.append(time.perf_counter() - t0)
            gov.torque(Q, DQ)
            counts["steps"] += 1
            if counts["steps"] % 10 == 0:
                # The step's copy is still gov._scene_now: the field's min distance and
                # the DSM's Δ recomputed on it are the step's own.
                info = gov.info
                assert ROBOT.near_pairs(q_v, gov._scene_now, gov.field._zeta)[3] == info["min_distance"]
                assert gov.dsm._core.evaluate(Q, DQ, q_v)["delta"] == info["delta"]
                counts["checked"] += 1

    errors = run_threads(perception, control, seconds=1.5)
    assert errors == []
    assert counts["updates"] > 100 and counts["steps"] > 20 and counts["checked"] >= 1, counts
    # Timing is the GIL's business (it switches threads every 5 ms); only a sanity bound.
    assert max(step_times) < 1.0


def test_scene_changes_during_a_dsm_evaluation():
    """The DSM reads the scene with the GIL released: a scene changed meanwhile (the old
    "Already mutably borrowed" panic) or removed from under it."""
    scene = SCENE.copy()
    dsm = erg.DynamicSafetyMargin(ROBOT, scene, CFG)
    added = []

    def evaluate(stop):
        while not stop.is_set():
            dsm.evaluate(Q, DQ, Q_V)

    def change(stop):
        k = 0
        while not stop.is_set():
            scene.update_human(PERSON, KEYPOINTS + 0.001 * (k % 7))
            added.append(scene.add_sphere([2.0, 2.0, float(k % 5)], 0.1))
            if len(added) > 3:
                scene.remove(added.pop(0))
            k += 1

    assert run_threads(evaluate, change, seconds=0.7) == []


def test_array_like_calling_back_into_erg():
    """An array-like whose conversion runs erg code on the same objects."""
    scene = SCENE.copy()
    dsm = erg.DynamicSafetyMargin(ROBOT, scene, CFG)

    class Sneaky:
        def __init__(self, value):
            self.value = value

        def __array__(self, dtype=None, copy=None):
            scene.update(IDS[5], radius=0.07)
            scene.update_human(PERSON, KEYPOINTS)
            ROBOT.gravity(Q)
            dsm.evaluate(Q, DQ, Q_V)
            return np.array(self.value, dtype=dtype)

    assert dsm.evaluate(Sneaky(Q), DQ, Q_V) == dsm.evaluate(Q, DQ, Q_V)
    np.testing.assert_array_equal(ROBOT.distances(Sneaky(Q), scene)["distance"], ROBOT.distances(Q, scene)["distance"])
    scene.update(IDS[5], center=Sneaky([0.4, 0.3, 0.75]))
    scene.update_human(PERSON, Sneaky(KEYPOINTS))


def test_robot_shared_between_threads():
    """A monitor thread using the controller's Robot: no call raises, every result is
    the single-threaded one."""
    qs = [np.clip(Q + 0.1 * k, ROBOT.q_min, ROBOT.q_max) for k in range(4)]
    expect = [(ROBOT.gravity(q), ROBOT.distances(q, SCENE)["distance"], ROBOT.near_pairs(q, SCENE, ZETA)[1]) for q in qs]

    def worker(stop):
        k = 0
        while not stop.is_set():
            i = k % len(qs)
            g, d, n = expect[i]
            assert np.array_equal(ROBOT.gravity(qs[i]), g)
            assert np.array_equal(ROBOT.distances(qs[i], SCENE)["distance"], d)
            assert np.array_equal(ROBOT.near_pairs(qs[i], SCENE, ZETA)[1], n)
            k += 1

    assert run_threads(worker, worker, worker, seconds=0.7) == []


def test_caller_array_rewritten_during_a_call():
    """The caller's array is copied before the GIL is released: a thread rewriting it
    meanwhile never produces a mix of the two configurations (torn reads)."""
    qa, qb = Q.copy(), np.clip(Q + 0.3, ROBOT.q_min, ROBOT.q_max)
    da, db = (ROBOT.distances(x, SCENE)["distance"] for x in (qa, qb))
    shared = qa.copy()
    results = []

    def writer(stop):
        k = 0
        while not stop.is_set():
            shared[:] = qa if k % 2 else qb
            k += 1

    def reader(stop):
        while not stop.is_set():
            results.append(ROBOT.distances(shared, SCENE)["distance"])

    assert run_threads(writer, reader, seconds=0.5) == []
    assert len(results) > 10
    for d in results:
        assert np.array_equal(d, da) or np.array_equal(d, db)


def test_one_dsm_from_two_threads():
    results = {}
    expect = DSM.evaluate(Q, DQ, Q_V)

    def worker(stop):
        while not stop.is_set():
            info = DSM._core.evaluate(Q, DQ, Q_V)
            results.setdefault("n", 0)
            results["n"] += 1
            assert info["delta"] == expect

    assert run_threads(worker, worker, seconds=0.5) == []
    assert results["n"] > 4


def test_scene_copy_from():
    a = SCENE.copy()
    b = erg.Scene()
    b.copy_from(a)
    assert scene_state(b) == scene_state(a) and b.ids == a.ids and b.human_ids == a.human_ids
    a.update(IDS[5], radius=0.2)
    assert scene_state(b) != scene_state(a)
    b.copy_from(a)
    b.copy_from(b)
    assert scene_state(b) == scene_state(a)
    np.testing.assert_array_equal(ROBOT.distances(Q, a)["distance"], ROBOT.distances(Q, b)["distance"])


# ---- no Rust allocation on the real-time path --------------------------------------------


def test_step_and_torque_allocate_nothing_in_rust():
    scene, _ = scenes.benchmark_scene()
    # The counter is process-wide: a planner thread (it runs beside the ticks, and may
    # allocate) would be counted with the tick's allocations.
    config = erg.Config(prediction={"horizon": benchmark.HORIZON, "dt": benchmark.DT}, planner={"enabled": False})
    gov = erg.Governor(ROBOT, scene, config)
    gov.reset(Q_V)
    gov.set_target(np.clip(Q_V + benchmark.QV_OFFSET, ROBOT.q_min, ROBOT.q_max))
    person = scene.human_ids[0]

    def tick():
        gov.step(Q, DQ, benchmark.DT)
        gov.torque(Q, DQ)

    for _ in range(30):
        tick()
    scene.update_human(person, KEYPOINTS)
    before = _core._allocation_count()
    for _ in range(300):
        tick()
    assert _core._allocation_count() - before == 0
    # Moving the person between ticks (another thread's work in a real loop) does not
    # change the layout: still nothing allocated.
    for k in range(100):
        scene.update_human(person, KEYPOINTS + 0.001 * k)
        tick()
    assert _core._allocation_count() - before == 0


def test_allocation_counter_counts():
    before = _core._allocation_count()
    ROBOT.distances(Q, SCENE)  # builds Vecs for its dict
    assert _core._allocation_count() > before
