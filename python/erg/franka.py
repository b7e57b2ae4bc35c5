"""The governor on a Franka Panda, through pylibfranka (``pip install 'erg[franka]'``).

:class:`FrankaArm` reads and commands the arm as ``erg.sim.control_loop`` reads and
commands the simulated plant, so the real loop is the simulated one: the same tick, the
same ``gov.step`` and ``gov.torque``. What the arm adds:

- libfranka adds gravity itself: the command is the PD part only, ``τ − g(q)`` (the
  controller model's ``g``), so gravity is compensated once, by the robot;
- the first command of a session is zero; every command is rate limited to
  1000 N·m/s per joint (libfranka's ``kMaxTorqueRate``, which its torque-control session
  does not apply for us) and the total torque kept within ``±τ_max``
  (``erg.sim.franka_command``; ``erg.sim.simulate(..., franka=True)`` models it);
- a deadline: a command computed from a state older than ``budget`` when it is ready is
  not sent (the robot holds the previous one for that cycle), ``q_v`` is held and the
  miss is counted; the next tick does not step but sends PD+g on the held ``q_v``
  (microseconds), so a slow step never leaves the robot on a stale command for more than
  one cycle in a row (:func:`erg.sim.control_loop`). A state's age runs from its arrival,
  estimated from the robot's clock (``RobotState.time``) and the smallest delay seen,
  so a state that waited in the socket while the process was not running counts as old;
- :meth:`FrankaArm.bring_to_rest`: ``q_v`` frozen, PD+g until the arm is still, then
  ``motion_finished``, after the run, an error or Ctrl-C.

:func:`run` plays a scenario's references, obstacles and people on the arm. Obstacles and
people seen by other threads reach the loop through a :class:`SceneFeed`.
"""

from __future__ import annotations

import gc
import importlib
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .governor import Governor
from .human import min_human_distance
from .metrics import REST_SPEED, run_metrics
from .scenarios import Scenario
from .sim import DT, MAX_TORQUE_RATE, SimResult, TickLog, control_loop, franka_command

__all__ = ["DEFAULT_BUDGET", "MAX_TORQUE_RATE", "FrankaArm", "SceneFeed", "checked_load", "import_pylibfranka", "run"]

#: The time from receiving a state to sending its command beyond which the command is
#: dropped, s: half the 1 ms cycle, the other half for the network and libfranka.
DEFAULT_BUDGET = 0.5e-3
#: The Panda's flange, the frame of ``set_load``'s centre of mass and inertia.
FLANGE = "panda_link8"
#: Longest wait for the arm to come to rest before the motion is finished anyway, s.
REST_TIMEOUT = 5.0
# Consecutive still cycles that count as at rest.
_STILL_CYCLES = 50
# Reads over which the arrival delay's minimum is taken (the two clocks drift apart).
_OFFSET_WINDOW = 1000
# Governor steps run before the motion starts: the first calls of a process are slow
# (tens of ms: caches, allocations), far beyond a 1 ms cycle.
_WARM_UP_STEPS = 20


def import_pylibfranka():
    """The pylibfranka module, or an ImportError saying how to install it."""
    try:
        return importlib.import_module("pylibfranka")
    except ImportError as exc:
        raise ImportError(f"pylibfranka is not installed ({exc}): pip install 'erg[franka]'") from None


def franka_errors(franka) -> tuple[type[BaseException], ...]:
    """The exceptions libfranka raises: in pylibfranka 0.21 ControlException and its
    siblings derive from RuntimeError, FrankaException from Exception."""
    return (franka.FrankaException, franka.ControlException, franka.NetworkException,
            franka.RealtimeException, franka.CommandException, franka.InvalidOperationException)


class SceneFeed:
    """Obstacle and people positions posted from any thread, applied by the control loop.

    A perception thread calls :meth:`post_obstacle` / :meth:`post_human` whenever it has
    a new position; the loop calls the feed once per tick, before ``gov.step``, and
    applies the newest post of each obstacle and person (older ones are superseded, never
    queued). The scene itself is only touched by the control thread, between steps, so a
    step never sees a half-updated scene. A post the scene rejects (``ValueError``) stops
    the run, and the arm is brought to rest: a person whose position is not known is not
    a person the arm can keep clear of.
    """

    def __init__(self):
        self._lock = threading.Lock()
        self._obstacles: dict[int, dict[str, Any]] = {}
        self._humans: dict[int, np.ndarray] = {}

    def post_obstacle(self, oid: int, **args) -> None:
        """New ``erg.Scene.update`` arguments of obstacle ``oid`` (e.g. ``center=...``)."""
        with self._lock:
            self._obstacles.setdefault(oid, {}).update(args)

    def post_human(self, hid: int, keypoints) -> None:
        """New key points of person ``hid`` (``erg.Scene.update_human``)."""
        keypoints = np.array(keypoints, dtype=np.float64)
        with self._lock:
            self._humans[hid] = keypoints

    def __call__(self, scene) -> None:
        with self._lock:
            obstacles, self._obstacles = self._obstacles, {}
            humans, self._humans = self._humans, {}
        for oid, args in obstacles.items():
            scene.update(oid, **args)
        for hid, keypoints in humans.items():
            scene.update_human(hid, keypoints)


class FrankaArm:
    """A Franka Panda under torque control, read and commanded as ``erg.plant.Plant`` is.

    Args:
        robot: a connected ``pylibfranka.Robot`` (or ``erg.fake_franka.Robot``).
        model: the controller's ``erg.Robot``: its gravity is subtracted from the PD+g
            torque (the robot adds its own) and its ``tau_max`` bounds the total torque.
        franka: the module ``robot`` comes from, for ``Torques`` and the exceptions
            (default: pylibfranka).
        load: the payload the robot compensates, (mass kg, centre of mass (3,) m in the
            flange frame, inertia (3, 3) kg·m² about it), declared with ``set_load`` at
            :meth:`start`; default none. ``model`` must carry the same (:func:`run` sees to it).
        budget: deadline from a state's arrival to its command, s.
        clock: the time source of the deadline, s (a fake robot's in tests).

    Attributes:
        misses: ticks whose command was not sent (:meth:`deadline_passed`).
        telemetry: per read: ``robot_time`` (s), ``success_rate``
            (``control_command_success_rate``), ``tau_sent`` (the command sent after it,
            N·m, NaN if none).
    """

    def __init__(self, robot, model, *, franka=None, load=None, budget: float = DEFAULT_BUDGET,
                 clock: Callable[[], float] = time.perf_counter):
        if not (np.isfinite(budget) and budget > 0.0):
            raise ValueError(f"budget must be > 0 s, got {budget}")
        self.franka = franka if franka is not None else import_pylibfranka()
        self.robot = robot
        self.model = model
        self.budget = float(budget)
        self.clock = clock
        self.tau_max = np.asarray(model.tau_max, dtype=np.float64)
        self.load = checked_load(load)
        self.errors = franka_errors(self.franka)
        self.misses = 0
        self.telemetry: dict[str, list] = {"robot_time": [], "success_rate": [], "tau_sent": []}
        self._control = None
        self._last_sent = np.zeros(model.nq)
        self._reads, self._offset, self._window_min = 0, np.inf, np.inf
        self.last_tau_applied = np.zeros(model.nq)

    # -- the Plant interface --------------------------------------------------------------

    def start(self) -> np.ndarray:
        """Declare the load, start torque control, read the first state and answer it
        with a zero command (the arm held by the robot's gravity compensation alone),
        so that every later command starts from zero within the rate limit.

        Returns:
            (nq,) the measured configuration, rad (reset the governor there).
        """
        mass, com, inertia = self.load
        self.robot.set_load(mass, com.tolist(), inertia.flatten(order="F").tolist())
        self._control = self.robot.start_torque_control()
        self._time = 0.0
        self._read()
        self._write(np.zeros(self.model.nq))
        self.last_tau_applied = self.model.gravity(self._q)
        return self._q.copy()

    def _read(self) -> None:
        state, duration = self._control.readOnce()
        now = self.clock()
        # Arrival = robot time + the smallest delay seen over the last window: the reads
        # that returned as soon as their state came in.
        self._state_time = state.time.to_sec()
        self._window_min = min(self._window_min, now - self._state_time)
        self._reads += 1
        if self._reads % _OFFSET_WINDOW == 0:
            self._offset, self._window_min = self._window_min, np.inf
        self._q = np.array(state.q, dtype=np.float64)
        self._dq = np.array(state.dq, dtype=np.float64)
        # The first read of a session reports zero time; the ticks are counted at DT.
        self._time += duration.to_sec()
        tel = self.telemetry
        tel["robot_time"].append(self._time)
        tel["success_rate"].append(float(state.control_command_success_rate))
        tel["tau_sent"].append(np.full(self.model.nq, np.nan))

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """The next state (q (nq,) rad, dq (nq,) rad/s): waits for it (``readOnce``)."""
        self._read()
        return self._q.copy(), self._dq.copy()

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The last measured state: on the arm, the only one there is."""
        return self._q.copy(), self._dq.copy()

    def deadline_passed(self) -> bool:
        """True if the last state is older than ``budget`` (from its estimated arrival):
        its command would be late. Counted in :attr:`misses`."""
        arrival = self._state_time + min(self._offset, self._window_min)
        late = self.clock() - arrival > self.budget
        self.misses += late
        return late

    def step(self, tau) -> None:
        """Send the PD+g torque ``tau`` (nq,) N·m for the current cycle: ``tau − g(q)``,
        rate limited and within ``±τ_max`` in total."""
        g = self.model.gravity(self._q)
        cmd = franka_command(tau, g, self._last_sent, self.tau_max)
        self._write(cmd)
        self.last_tau_applied = cmd + g

    def _write(self, cmd: np.ndarray, finished: bool = False) -> None:
        torques = self.franka.Torques(cmd.tolist())
        torques.motion_finished = finished
        # Taken as sent before it is: if writeOnce is interrupted after sending, the next
        # command must still be within the rate limit of this one.
        self._last_sent = cmd
        self.telemetry["tau_sent"][-1] = cmd
        self._control.writeOnce(torques)

    # -- the end of a session -------------------------------------------------------------

    def bring_to_rest(self, gov: Governor, timeout: float = REST_TIMEOUT) -> dict[str, Any]:
        """Hold ``q_v`` (no more steps), run PD+g until every |q̇_i| < ``REST_SPEED`` for
        50 cycles or ``timeout`` s have passed, then end the motion (``motion_finished``).
        The deadline holds here too: a command that would be late is not sent (if none
        can be sent in time, the robot's communication reflex stops the arm).

        Returns:
            ``at_rest`` (bool), ``time`` (s of robot time spent), ``max_speed`` (rad/s at the end),
            ``error`` (what stopped it early, or None).
        """
        still, start, error = 0, self._time, None
        try:
            while still < _STILL_CYCLES and self._time - start < timeout:
                q, dq = self.measure()
                tau = gov.torque(q, dq)
                if not self.deadline_passed():
                    self.step(tau)
                still = still + 1 if np.abs(dq).max() < REST_SPEED else 0
            self._write(self._last_sent, finished=True)
        except KeyboardInterrupt:
            error = "interrupted again (Ctrl-C) while coming to rest: motion ended at once"
            self._finish_quietly()
        except self.errors as exc:
            error = f"{type(exc).__name__}: {exc}"
        return {"at_rest": still >= _STILL_CYCLES, "time": self._time - start,
                "max_speed": float(np.abs(self._dq).max()), "error": error}

    def _finish_quietly(self) -> None:
        try:
            self._write(self._last_sent, finished=True)
        except self.errors:
            pass


@dataclass
class Stop:
    """Why and how a run on the arm ended: ``reason`` (None: the scenario ran to its end),
    ``rest`` (:meth:`FrankaArm.bring_to_rest`'s result)."""

    reason: str | None
    rest: dict[str, Any]


def checked_load(load) -> tuple[float, np.ndarray, np.ndarray]:
    """``load`` (mass kg, centre of mass (3,) m in the flange frame, inertia (3, 3) kg·m²;
    None: no load) as ``(float, float64 array, float64 array)``, or ValueError.
    """
    mass, com, inertia = load if load is not None else (0.0, np.zeros(3), np.zeros((3, 3)))
    com, inertia = np.asarray(com, dtype=np.float64), np.asarray(inertia, dtype=np.float64)
    if (not (np.isfinite(mass) and mass >= 0.0) or com.shape != (3,) or inertia.shape != (3, 3)
            or not (np.isfinite(com).all() and np.isfinite(inertia).all())):
        raise ValueError("load must be (mass >= 0 kg, centre of mass (3,), inertia (3, 3)), all finite, "
                         f"got mass {mass}, centre of mass {com.tolist()}, inertia {inertia.tolist()}")
    return float(mass), com, inertia


def _ee_payload(model, mass: float, com: np.ndarray, inertia: np.ndarray):
    """A load in ``set_load``'s flange frame as ``Governor.set_payload`` takes it: (mass,
    centre of mass, inertia) in ``model``'s end-effector frame."""
    q = 0.5 * (model.q_min + model.q_max)  # any q: both frames are on the last link
    T = np.linalg.inv(model.frame_placement(q)) @ model.frame_placement(q, FLANGE)
    R = T[:3, :3]
    return mass, R @ com + T[:3, 3], R @ inertia @ R.T


def _warm_up(gov: Governor, scene, q: np.ndarray) -> None:
    """Make the tick's first calls while the arm is still idle, then reset ``gov``."""
    robot, dq = gov.robot, np.zeros(gov.nq)
    gov.reset(q)
    for _ in range(_WARM_UP_STEPS):
        gov.step(q, dq, DT)
        gov.torque(q, dq)
    robot.min_distance(q, scene)
    robot.min_self_distance(q)
    min_human_distance(robot, q, scene)
    robot.frame_jacobian(q)
    robot.frame_placement(q)
    gov.reset(q)


def run(scenario: Scenario, robot, *, franka=None, progress: Callable[[int, int], None] | None = None,
        load=None, budget: float = DEFAULT_BUDGET, clock: Callable[[], float] = time.perf_counter,
        feed: SceneFeed | None = None) -> SimResult:
    """Run ``scenario``'s references, obstacles and people on the arm (its ``[plant]`` and
    ``[initial]`` are the simulation's and are not used: the arm starts where it is).

    Args:
        scenario: a loaded scenario.
        robot: a connected ``pylibfranka.Robot`` (or ``erg.fake_franka.Robot``).
        franka, load, budget, clock: as in :class:`FrankaArm`; the load is also declared to
            the governor (``Governor.set_payload``).
        progress: as in ``erg.sim.simulate``.
        feed: obstacles and people posted by other threads, applied every tick.

    Returns:
        An ``erg.sim.SimResult`` over the ticks run, its ``log`` the simulation's
        (``q``, ``dq`` measured) plus ``deadline_miss``, ``robot_time`` and
        ``control_command_success_rate`` (N,), ``tau_sent`` (N, nq, NaN on a miss);
        its ``metrics`` the simulation's plus ``deadline_misses``, ``held_ticks`` (ticks
        after a miss that sent PD+g on the held ``q_v`` without a step),
        ``control_command_success_rate`` (min, mean), ``stop`` (:class:`Stop` as a dict),
        ``load`` (the declared ``mass`` kg and ``com`` m, flange frame).
        A libfranka error raised before the motion started propagates.
    """
    model = scenario.build_robot()
    scene, ids = scenario.build_scene()
    gov = Governor(model, scene, scenario.config)
    arm = FrankaArm(robot, model, franka=franka, load=load, budget=budget, clock=clock)
    if arm.load[0] > 0.0:
        # The controller's model carries the load the robot compensates: the DSM predicts
        # with it, and the gravity taken off the command (so the total kept within ±τ_max)
        # is the robot's.
        gov.set_payload(*_ee_payload(model, *arm.load))
        arm.model = gov.robot
    _warm_up(gov, scene, np.array(robot.read_once().q, dtype=np.float64))
    gov.reset(arm.start())
    log = TickLog(int(round(scenario.duration / DT)), model.nq, deadline=True)
    reason = None
    # The tick's temporaries are freed by reference counting; a cyclic collection in the
    # middle of a tick would cost milliseconds. Collect now, not during the motion.
    gc_was_enabled = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        control_loop(scenario, gov, scene, ids, arm, log, progress, deadline=arm.deadline_passed, feed=feed)
    except KeyboardInterrupt:
        reason = "interrupted (Ctrl-C)"
    except arm.errors as exc:
        reason = f"libfranka {type(exc).__name__}: {exc}"
    except Exception as exc:
        reason = f"{type(exc).__name__}: {exc}"
    # After a libfranka error the robot has usually aborted the motion itself (a reflex
    # engages the brakes); the attempt then ends at once, its error in the report.
    try:
        stop = Stop(reason, arm.bring_to_rest(gov))
    finally:
        if gc_was_enabled:
            gc.enable()

    arrays = log.arrays()
    n = log.ticks
    tel = arm.telemetry
    # The telemetry's first row is the start's read; tick k is row k + 1.
    arrays["robot_time"] = np.array(tel["robot_time"][1 : n + 1])
    arrays["control_command_success_rate"] = np.array(tel["success_rate"][1 : n + 1])
    arrays["tau_sent"] = np.array(tel["tau_sent"][1 : n + 1]).reshape(n, model.nq)
    metrics = run_metrics(scenario, model, arrays) if n else {"scenario": scenario.name, "ticks": 0}
    rate = arrays["control_command_success_rate"]
    metrics.update(
        deadline_misses=int(arrays["deadline_miss"].sum()),
        held_ticks=int(arrays["held"].sum()),
        control_command_success_rate={"min": float(rate.min()) if n else None,
                                      "mean": float(rate.mean()) if n else None},
        stop={"reason": stop.reason, "rest": stop.rest},
        load={"mass": arm.load[0], "com": arm.load[1].tolist()},
    )
    return SimResult(scenario, arrays, metrics)
