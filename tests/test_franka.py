"""erg.franka on erg.fake_franka: gravity compensated once, a zero first command, the rate
and torque limits, the deadline, the way to rest after an error, and the real loop
reproducing the simulation; and the names it uses against the real pylibfranka."""

from __future__ import annotations

import dataclasses
import json
import functools
import subprocess
import sys
import threading

import numpy as np
import pytest

import erg
from erg import fake_franka as ff
from erg import scenarios
from erg.franka import MAX_TORQUE_RATE, FrankaArm, SceneFeed, _ee_payload, run
from erg.plant import Plant
from erg.scenarios import Reference
from erg.sim import DT, simulate

Q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
# The simulator counts faults in reads of the session; read 0 is FrankaArm.start's, so
# the control loop's tick k is read READ + k.
READ = 1


def ideal_timing(plant: dict) -> dict:
    """A scenario's plant without measurement noise and delay: libfranka compensates
    gravity at the true state, the simulation at the measured one, so only then do the
    two loops apply the same torques."""
    return {k: v for k, v in plant.items() if k not in ("noise_q", "noise_dq", "delay_ticks")}


def scenario(name: str, duration: float, ideal: bool = True, **changes):
    sc = scenarios.load(name).with_duration(duration)
    changes.setdefault("plant", ideal_timing(sc.plant) if ideal else sc.plant)
    return dataclasses.replace(sc, **changes)


def run_fake(sc, address: str, feed=None, **faults):
    """Run ``sc`` on a fake Panda (the scenario's plant and start, virtual time)."""
    sim = ff.Simulator(sc.build_plant(), sc.initial_q, **faults).serve(address)
    return run(sc, ff.Robot(address), franka=ff, clock=sim.clock, feed=feed), sim


@functools.lru_cache(maxsize=None)
def reach_run():
    # Far targets, aggressive gains and velocities 10x noisier than the scenario's (the
    # governor's step alone keeps the PD part's jumps under 1 N·m a tick): the rate limiter binds.
    sc = scenario("reach", 0.6, ideal=False)
    return run_fake(dataclasses.replace(sc, plant={**sc.plant, "noise_dq": 1e-2}), "reach")


def test_gravity_is_compensated_once():
    # Holding still at Q0: the PD part is zero, so the robot is sent nothing but zeros
    # and applies its own gravity compensation; twice the gravity would lift the arm.
    sc = scenario("reach", 0.3, plant={}, initial_q=Q0, references=(Reference(0.0, q=Q0),))
    sc = dataclasses.replace(sc, expect=dataclasses.replace(sc.expect, target=0))
    result, sim = run_fake(sc, "still")
    sent = np.array(sim.commands)
    assert np.abs(sent).max() < 1e-9
    np.testing.assert_allclose(sim.plant.last_tau_applied, sim.gravity(Q0), atol=1e-9)
    assert np.abs(result.log["q"] - Q0).max() < 1e-9
    # What the log calls applied is the total torque: the PD part plus gravity.
    np.testing.assert_allclose(result.log["tau_applied"][-1], sim.gravity(Q0), atol=1e-9)


def test_a_declared_load_is_the_controllers_too():
    # 1.5 kg off the flange's axis: the robot compensates its gravity (set_load), and the
    # controller's model carries it, so the total torque it keeps within ±τ_max and logs
    # is the robot's, and its dynamics are the robot's.
    com, inertia = np.array([0.02, -0.01, 0.08]), np.diag([4e-3, 3e-3, 2e-3]) + 5e-4
    load = (1.5, com, inertia)
    plant = Plant.panda(payload_frame="panda_link8", payload_mass=1.5, payload_com=com, payload_inertia=inertia)
    sc = scenario("reach", 0.2, plant={}, initial_q=Q0, references=(Reference(0.0, q=Q0),))
    sc = dataclasses.replace(sc, expect=dataclasses.replace(sc.expect, target=0))
    sim = ff.Simulator(plant, Q0).serve("load")
    result = run(sc, ff.Robot("load"), franka=ff, clock=sim.clock, load=load)
    assert sim.load[0] == 1.5 and not sim.errors
    assert np.abs(np.array(sim.commands)).max() < 1e-9  # held by the robot's compensation
    np.testing.assert_allclose(result.log["tau_applied"][-1], sim.gravity(Q0), atol=1e-9)
    state = ff.Robot("load").read_once()
    robot = erg.panda().with_payload(*_ee_payload(erg.panda(), *load))
    mass = np.array(ff.Robot("load").load_model().mass(state)).reshape(7, 7, order="F")
    np.testing.assert_allclose(robot.mass_matrix(state.q), mass, atol=1e-9)


def test_first_command_is_zero_and_the_rate_and_torque_limits_hold():
    result, sim = reach_run()
    sent = np.array(sim.commands)
    assert np.array_equal(sent[0], np.zeros(7))
    steps = np.abs(np.diff(sent, axis=0))
    assert steps.max() <= MAX_TORQUE_RATE * DT * (1 + 1e-12)
    # The limiter did act: without it the PD part would have jumped further.
    wanted = result.log["tau"] - result.log["tau_applied"] + result.log["tau_sent"]
    assert np.abs(np.diff(wanted, axis=0)).max() > MAX_TORQUE_RATE * DT
    assert np.all(np.abs(result.log["tau_applied"]) <= sim.plant.tau_max + 1e-9)
    # The robot's own checks (rate and total torque at the true state) never fired.
    assert not sim.errors and sim.finished and sim.late_commands == 0


def test_torque_limit_and_rate_of_a_single_command():
    sim = ff.Simulator(q0=Q0).serve("unit")
    model = scenarios.load("reach").build_robot()
    arm = FrankaArm(ff.Robot("unit"), model, franka=ff, clock=sim.clock)
    arm.start()
    assert len(sim.commands) == 1 and np.array_equal(sim.commands[0], np.zeros(7))  # the start's
    g = model.gravity(Q0)
    for _ in range(30):
        arm.measure()
        arm.step(g + 500.0)
    q, _ = arm.state
    sent = sim.commands[-1]
    # 1 N·m a tick towards 500 N·m, capped where the total reaches tau_max.
    np.testing.assert_allclose(sent, np.minimum(30.0, model.tau_max - model.gravity(q)), atol=1e-9)
    assert not sim.errors


def test_a_slow_tick_sends_nothing_late_and_holds_q_v():
    sc = scenario("reach", 0.15)
    result, sim = run_fake(sc, "slow", slow_ticks={READ + 60: 2.5e-3})
    log = result.log
    assert np.flatnonzero(log["deadline_miss"]).tolist() == [60]
    assert result.metrics["deadline_misses"] == 1
    assert sim.late_commands == 0  # nothing stale reached the robot
    np.testing.assert_array_equal(log["q_v"][60], log["q_v"][59])  # held
    assert np.isnan(log["tau_sent"][60]).all()
    # The robot ran on through the stall (two cycles on the held command); the next tick
    # does not step: it sends PD+g on the held q_v from the newest state at once, and
    # the one after steps again.
    assert log["robot_time"][61] - log["robot_time"][60] == pytest.approx(2e-3)
    assert np.flatnonzero(log["held"]).tolist() == [61] and result.metrics["held_ticks"] == 1
    np.testing.assert_array_equal(log["q_v"][61], log["q_v"][59])
    np.testing.assert_array_equal(log["tau_sent"][61], sim.commands[61])  # sent, PD+g on the held q_v
    assert np.abs(log["q_v"][62] - log["q_v"][61]).max() > 0.0
    assert result.metrics["stop"]["reason"] is None and not sim.errors


def test_a_state_handed_over_late_counts_from_its_arrival():
    # The state of tick 30 waits 0.7 ms before the loop gets it, and the tick then takes
    # 0.4 ms: only 0.4 ms since readOnce returned, but 1.1 ms since the robot sent it,
    # past the end of its cycle. The command is not sent.
    sc = scenario("reach", 0.1)
    result, sim = run_fake(sc, "late-read", late_reads={READ + 30: 0.7e-3}, slow_ticks={READ + 30: 0.4e-3})
    assert np.flatnonzero(result.log["deadline_miss"]).tolist() == [30]
    assert sim.late_commands == 0 and not sim.errors


def test_a_dropped_packet_lowers_the_success_rate_only():
    sc = scenario("reach", 0.15)
    result, sim = run_fake(sc, "drop", dropped={READ + 40})
    rate = result.log["control_command_success_rate"]
    # Counted over the cycles so far (at most the last 100): 41 of the first 42.
    assert rate[40] == 1.0 and rate[41] == pytest.approx(41 / 42)
    assert result.metrics["control_command_success_rate"]["min"] == pytest.approx(41 / 42)
    assert result.metrics["deadline_misses"] == 0 and not sim.errors


class Fault:
    """A scene feed that raises ``exc`` at tick ``k``."""

    def __init__(self, k: int, exc: BaseException):
        self.k, self.exc, self.ticks = k, exc, 0

    def __call__(self, scene):
        self.ticks += 1
        if self.ticks > self.k:
            raise self.exc


@pytest.mark.parametrize(
    "exc, reason",
    [
        (KeyboardInterrupt(), "interrupted (Ctrl-C)"),
        (ValueError("bad key points"), "ValueError: bad key points"),
        (ff.FrankaException("model library"), "libfranka FrankaException: model library"),
    ],
)
def test_an_exception_brings_the_arm_to_rest(exc, reason):
    # Mid-swing (reach lifts the stretched arm at full torque), 0.25 s in.
    sc = scenario("reach", 1.0)
    result, sim = run_fake(sc, f"fault-{type(exc).__name__}", feed=Fault(250, exc))
    stop = result.metrics["stop"]
    assert stop["reason"] == reason and result.metrics["ticks"] == 250
    assert np.abs(result.log["dq"][-1]).max() > 0.1  # it was moving
    rest = stop["rest"]
    assert rest["at_rest"] and rest["error"] is None and rest["time"] > 0.05
    _, dq = sim.plant.state
    assert np.abs(dq).max() < 0.01
    assert sim.finished and not sim.errors and sim.late_commands == 0


def test_a_reflex_is_reported():
    sc = scenario("reach", 0.3)
    result, sim = run_fake(sc, "reflex", control_exception_at=READ + 100)
    stop = result.metrics["stop"]
    assert stop["reason"].startswith("libfranka ControlException") and "joint_reflex" in stop["reason"]
    assert result.metrics["ticks"] == 100
    # The robot stopped the motion itself; the way to rest reports that it could not run.
    assert not stop["rest"]["at_rest"] and "ControlException" in stop["rest"]["error"]


def test_persistent_misses_end_in_a_communication_reflex():
    sc = scenario("reach", 0.2)
    result, sim = run_fake(sc, "starved", slow_ticks={READ + k: 0.8e-3 for k in range(50, 200)})
    assert "communication_constraints_violation" in result.metrics["stop"]["reason"]
    assert result.metrics["deadline_misses"] == ff.MAX_LOST_CYCLES
    assert sim.late_commands == 0


@pytest.mark.parametrize("name", ["human-pass", "pose"])
def test_the_real_loop_reproduces_the_simulation(name):
    # The same scenario on the same ideal plant, perfect timing: the same trajectory, to
    # rounding (the robot's gravity is Pinocchio's). The ideal plant because the real
    # loop's first tick comes one cycle after its zero start command, through which an
    # arm heavier than the model would sag. The simulation commands the plant as the arm
    # is commanded (franka=True): the robot refuses a torque faster than 1000 N·m/s, so
    # the real loop must rate limit, and pose's first ticks (stiff gains, Δ ≈ 4 rad/s,
    # q_v braking at 50 rad/s² instead of the default 2, which keeps the jumps under the
    # limit) ask for more.
    sc = scenario(name, 0.5, plant={})
    if name == "pose":
        sc = dataclasses.replace(sc, config=sc.config.updated({"governor": {"deceleration": 50.0}}))
    expected = simulate(sc, franka=True).log
    result, sim = run_fake(sc, f"same-{name}")
    got = result.log
    assert result.metrics["ticks"] == expected["t"].size
    for key in ("q", "dq", "q_v", "q_r", "tau", "tau_applied", "delta", "ee_position",
                "min_obstacle_distance", "min_self_distance"):
        np.testing.assert_allclose(got[key], expected[key], rtol=0, atol=1e-9, err_msg=key)
    assert np.array_equal(got["limiting"], expected["limiting"])
    assert result.metrics["deadline_misses"] == 0 and sim.late_commands == 0
    if name == "pose":  # the limiter did act, and the plain simulation differs by it
        assert np.abs(np.diff(got["tau_sent"], axis=0)).max() == pytest.approx(MAX_TORQUE_RATE * DT)
        assert np.abs(simulate(sc).log["q"] - got["q"]).max() > 1e-6


def test_scene_feed_applies_the_newest_post_from_another_thread():
    robot = erg.panda()
    scene = erg.Scene()
    ball = scene.add_sphere([0.5, 0.0, 0.4], 0.05)
    feed = SceneFeed()
    poster = threading.Thread(target=lambda: [feed.post_obstacle(ball, center=[0.5 + 0.1 * i, 0.0, 0.4])
                                              for i in range(1, 6)])
    poster.start()
    poster.join()
    before = robot.min_distance(Q0, scene)
    feed(scene)  # only the newest post (x = 1.0) is applied
    at_newest = robot.min_distance(Q0, scene)
    reference = erg.Scene()
    reference.add_sphere([1.0, 0.0, 0.4], 0.05)
    assert at_newest > before and at_newest == pytest.approx(robot.min_distance(Q0, reference))
    feed(scene)  # nothing new: nothing changes
    assert robot.min_distance(Q0, scene) == at_newest


def test_a_miss_keeps_the_target():
    # q_v is held by undoing the step: the target must survive it.
    sc = scenario("reach", 0.1)
    result, _ = run_fake(sc, "miss-target", slow_ticks={READ + 5: 1e-3})
    assert result.log["deadline_miss"][5]
    np.testing.assert_array_equal(result.log["q_r"][5:], np.broadcast_to(sc.references[0].q, (95, 7)))


def test_erg_imports_without_pylibfranka():
    code = (
        "import sys; sys.modules['pylibfranka'] = None\n"
        "import erg, erg.franka, erg.cli\n"
        "try:\n    erg.franka.import_pylibfranka()\nexcept ImportError as e:\n    print(e)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "pip install 'erg[franka]'" in r.stdout


# -- the real pylibfranka ----------------------------------------------------------------


class Spy:
    """Wraps a module or object and records every attribute the adapter touches, as
    (class or module name, attribute)."""

    def __init__(self, target, used: set):
        object.__setattr__(self, "_target", target)
        object.__setattr__(self, "_used", used)

    def _owner(self) -> str:
        t = self._target
        return "module" if isinstance(t, type(sys)) else (t.__name__ if isinstance(t, type) else type(t).__name__)

    def __getattr__(self, name):
        self._used.add((self._owner(), name))
        return spy(getattr(self._target, name), self._used)

    def __setattr__(self, name, value):
        self._used.add((self._owner(), name))
        setattr(self._target, name, value)

    def __call__(self, *args, **kwargs):
        return spy(self._target(*args, **kwargs), self._used)


def spy(value, used):
    if isinstance(value, type) and issubclass(value, BaseException):
        return value  # caught by `except`: must stay the class
    if isinstance(value, tuple):
        return tuple(spy(v, used) for v in value)
    if type(value).__module__ == ff.__name__ or isinstance(value, type(sys)) or (
        isinstance(value, type) and value.__module__ == ff.__name__
    ) or callable(value) and getattr(value, "__self__", None) is not None and type(value.__self__).__module__ == ff.__name__:
        return Spy(value, used)
    return value


def test_the_adapter_uses_only_names_the_real_module_has():
    real = pytest.importorskip("pylibfranka")
    # Torques as the adapter builds it.
    t = real.Torques(np.zeros(7).tolist())
    t.motion_finished = True
    assert t.tau_J == [0.0] * 7 and t.motion_finished

    # Every name the adapter touches in a run (with a miss and the way to rest).
    used: set = set()
    sc = scenario("reach", 0.05)
    sim = ff.Simulator(sc.build_plant(), sc.initial_q, slow_ticks={10: 1e-3}).serve("spy")
    franka = Spy(ff, used)
    run(sc, franka.Robot("spy"), franka=franka, clock=sim.clock)
    assert ("ActiveControlBase", "readOnce") in used and ("Torques", "motion_finished") in used
    for owner, name in used:
        where = real if owner == "module" else getattr(real, owner)
        assert hasattr(where, name), f"pylibfranka has no {owner}.{name}"

    # And the whole fake: its public names are the real module's.
    for name in ff.__all__:
        assert hasattr(real, name), name
        fake_cls, real_cls = getattr(ff, name), getattr(real, name)
        public = {a for a in dir(fake_cls) if not a.startswith("_")}
        assert public <= set(dir(real_cls)), (name, public - set(dir(real_cls)))
        if issubclass(fake_cls, BaseException):
            assert [c.__name__ for c in fake_cls.__mro__[1:]] == [c.__name__ for c in real_cls.__mro__[1:]]
    fields = set(vars(ff.RobotState()))
    assert fields <= set(dir(real.RobotState)), fields - set(dir(real.RobotState))
    for enum in ("RealtimeConfig", "RobotMode"):
        fake_members = {n: getattr(getattr(ff, enum), n).value for n in getattr(ff, enum)._names.values()}
        assert fake_members == {n: m.value for n, m in getattr(real, enum).__members__.items()}


# -- erg run --------------------------------------------------------------------------------


def erg_cli(*args, stdin=None):
    return subprocess.run([sys.executable, "-m", "erg", "run", *map(str, args)], capture_output=True, text=True,
                          timeout=300, stdin=subprocess.DEVNULL if stdin is None else stdin)


def test_run_writes_the_simulation_outputs_plus_the_robot_numbers(tmp_path):
    # In real time on a shared machine the loop may miss deadlines and the fake robot may
    # then abort: whatever happens, the outputs are written and say so.
    out = tmp_path / "run"
    r = erg_cli("reach", "--fake", "--duration", 0.05, "--out", out, "--no-plots")
    assert r.returncode in (0, 1, 3), r.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert {"deadline_misses", "control_command_success_rate", "stop"} <= set(metrics)
    assert "deadline misses:" in r.stdout and "stopped:" in r.stdout
    with np.load(out / "log.npz") as log:
        assert {"deadline_miss", "robot_time", "tau_sent", "q", "q_v"} <= set(log.files)


def test_run_plots_from_the_measured_state(tmp_path):
    from erg.plots import save_plots

    result, _ = run_fake(scenario("reach", 0.1), "plots")
    assert {p.name for p in save_plots(result, tmp_path)} >= {"joint_positions.png", "torques.png"}


def test_run_declares_the_load_given_on_the_command_line(tmp_path):
    out = tmp_path / "run"
    r = erg_cli("reach", "--fake", "--duration", 0.02, "--out", out, "--no-plots", "--load", 0.5,
                "--load-com", 0, 0, 0.05)
    assert r.returncode in (0, 1, 3), r.stderr
    assert json.loads((out / "metrics.json").read_text())["load"] == {"mass": 0.5, "com": [0.0, 0.0, 0.05]}


@pytest.mark.parametrize("args", [("--load", -1), ("--load", "nan"), ("--load", 1, "--load-com", 0, "inf", 0)])
def test_run_refuses_a_bad_load(args):
    r = erg_cli("reach", "--fake", *args)
    assert r.returncode == 2 and "--load" in r.stderr


def test_run_needs_an_address_or_fake():
    r = erg_cli("reach")
    assert r.returncode == 2 and "--robot-ip IP is required" in r.stderr


def test_run_asks_before_moving_a_real_arm():
    pytest.importorskip("pylibfranka")
    r = erg_cli("reach", "--robot-ip", "127.0.0.1")  # stdin empty: no answer
    assert r.returncode == 3 and "Type 'yes' to start" in r.stdout + r.stderr
    assert "not confirmed, nothing moved" in r.stderr


def test_run_reports_a_robot_it_cannot_reach():
    pytest.importorskip("pylibfranka")
    r = erg_cli("reach", "--robot-ip", "127.0.0.1", "--yes", "--ignore-realtime")
    assert r.returncode == 3 and "the motion could not start: NetworkException" in r.stderr
