"""A stand-in for ``pylibfranka`` (0.21): the same class, method and field names, backed by
the simulated arm (``erg.plant.Plant``) instead of a Franka Panda on the network.

Code written against pylibfranka runs unchanged against this module: ``erg run --fake``
and the tests drive ``erg.franka.FrankaArm`` through it. Every public name here is one
of pylibfranka's (a test checks it against the real module). The robot's side, which
pylibfranka does not have, is :class:`Simulator`: it is served at an address and a
:class:`Robot` built with that address connects to it::

    sim = Simulator(q0=q).serve("fake")
    robot = Robot("fake", RealtimeConfig.kIgnore)

What the simulator does as the robot does:

- one control cycle per millisecond; ``readOnce`` returns the newest state and the robot
  time since the previous read (zero for the first read of a control session);
- a torque command is applied *on top of gravity*: the robot adds ``g(q)`` of its own
  model (the nominal Panda plus the load declared with ``set_load``) at the true state;
- a command that reaches the robot after its cycle has ended is discarded, a cycle
  without a command holds the previous one, and ``control_command_success_rate`` is the
  fraction of the last 100 cycles that received one in time; after
  ``MAX_LOST_CYCLES`` cycles in a row without one the motion is aborted
  (``communication_constraints_violation``);
- the robot's checks abort the motion with a reflex (the next ``readOnce`` raises
  ``ControlException``, ``robot_mode`` becomes ``Reflex``): a command that changes by
  faster than 1000 N·m/s on a joint since the previous command received
  (``controller_torque_discontinuity``) or whose total
  torque exceeds the joint's limit (``tau_j_range_violation``).

Faults to inject: ``slow_ticks`` (the controller's computation of that tick takes longer,
on the simulator's clock), ``late_reads`` (a state handed over late), ``dropped`` (that tick's command is lost on the network),
``control_exception_at`` (a reflex at that tick). Timing is virtual unless ``realtime``:
the controller's computation takes no time at all, so runs are exactly repeatable.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np
import pinocchio as pin

from .plant import Plant

__all__ = [
    "ActiveControlBase",
    "CommandException",
    "ControlException",
    "Duration",
    "Errors",
    "FrankaException",
    "InvalidOperationException",
    "Model",
    "NetworkException",
    "RealtimeConfig",
    "RealtimeException",
    "Robot",
    "RobotMode",
    "RobotState",
    "Torques",
]

#: The robot's control period, s.
CYCLE = 1e-3
#: libfranka's bound on the rate of a torque command, N·m/s per joint (kMaxTorqueRate).
MAX_TORQUE_RATE = 1000.0
# Cycles over which the command success rate is counted.
_SUCCESS_WINDOW = 100
#: Consecutive cycles without a command after which the robot aborts the motion
#: (``communication_constraints_violation``). libfranka does not publish its threshold;
#: this one is an assumption of the simulator.
MAX_LOST_CYCLES = 20
# The flange, the frame of set_load's centre of mass; the end effector of O_T_EE.
_FLANGE = "panda_link8"
_EE = "panda_hand_tcp"


# -- exceptions: in pylibfranka 0.21 only FrankaException derives from Exception directly --


class FrankaException(Exception):
    pass


class ControlException(RuntimeError):
    pass


class NetworkException(RuntimeError):
    pass


class RealtimeException(RuntimeError):
    pass


class CommandException(RuntimeError):
    pass


class InvalidOperationException(RuntimeError):
    pass


# -- value types ------------------------------------------------------------------------


class _Enum:
    """pybind11's enum: ``name``, ``value``, members as class attributes."""

    _names: dict[int, str] = {}

    def __init__(self, value: int):
        if int(value) not in self._names:
            raise ValueError(f"{type(self).__name__}: no member with value {value}")
        self._value = int(value)

    @property
    def name(self) -> str:
        return self._names[self._value]

    @property
    def value(self) -> int:
        return self._value

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and other._value == self._value

    def __hash__(self) -> int:
        return self._value

    def __repr__(self) -> str:
        return f"<{type(self).__name__}.{self.name}: {self._value}>"


def _members(cls):
    for value, name in cls._names.items():
        setattr(cls, name, cls(value))
    return cls


@_members
class RealtimeConfig(_Enum):
    _names = {0: "kEnforce", 1: "kIgnore"}


@_members
class RobotMode(_Enum):
    _names = {0: "Other", 1: "Idle", 2: "Move", 3: "Guiding", 4: "Reflex", 5: "UserStopped",
              6: "AutomaticErrorRecovery"}


class Errors:
    """The robot's error flags (the ones this simulator can raise); true if any is set."""

    _FLAGS = ("controller_torque_discontinuity", "tau_j_range_violation", "joint_reflex",
              "communication_constraints_violation")

    def __init__(self, flags=()):
        self._set = frozenset(flags)

    def __bool__(self) -> bool:
        return bool(self._set)

    def __str__(self) -> str:
        return "[" + ", ".join(f'"{f}"' for f in self._FLAGS if f in self._set) + "]"

    controller_torque_discontinuity = property(lambda self: "controller_torque_discontinuity" in self._set)
    tau_j_range_violation = property(lambda self: "tau_j_range_violation" in self._set)
    joint_reflex = property(lambda self: "joint_reflex" in self._set)
    communication_constraints_violation = property(lambda self: "communication_constraints_violation" in self._set)


class Duration:
    """A robot time span, a whole number of milliseconds."""

    def __init__(self, milliseconds: int = 0):
        self._ms = int(milliseconds)

    def to_sec(self) -> float:
        return self._ms / 1000.0


class RobotState:
    """The fields of pylibfranka's RobotState that the simulator fills (lists, as
    pylibfranka returns them; matrices column-major)."""

    def __init__(self):
        self.q = [0.0] * 7
        self.dq = [0.0] * 7
        self.q_d = [0.0] * 7
        self.dq_d = [0.0] * 7
        self.tau_J = [0.0] * 7
        self.tau_J_d = [0.0] * 7
        self.O_T_EE = [0.0] * 16
        self.m_load = 0.0
        self.F_x_Cload = [0.0] * 3
        self.I_load = [0.0] * 9
        self.control_command_success_rate = 0.0
        self.robot_mode = RobotMode.Idle
        self.current_errors = Errors()
        self.last_motion_errors = Errors()
        self.time = Duration(0)


class Torques:
    """A torque command, N·m, on top of the gravity the robot compensates itself."""

    def __init__(self, tau_J):
        tau = [float(x) for x in tau_J]
        if len(tau) != 7:
            raise TypeError(f"Torques(): 7 joint torques expected, got {len(tau)}")
        self.tau_J = tau
        self.motion_finished = False


# -- the robot side -------------------------------------------------------------------------

_SERVERS: dict[str, "Simulator"] = {}


class Simulator:
    """The robot behind :class:`Robot`: a Panda plant stepped once per control cycle.

    Args:
        plant: the simulated arm (default: an ideal ``Plant.panda()``); reset to ``q0``.
        q0: (7,) start configuration, rad (default: the plant's current one).
        realtime: pace the cycles on the wall clock (``readOnce`` waits for the next
            millisecond, a late command is late in wall time), as ``erg run --fake``
            does; otherwise time is virtual and advances only by cycles and stalls.
        slow_ticks: {control tick: seconds}: the controller's computation of that tick
            (counted in reads of the session, from 0) takes this much longer.
        late_reads: {control tick: seconds}: that state reaches the controller this long
            (less than a cycle) after the robot sent it, as when the controller's process
            was not running when it arrived.
        dropped: control ticks whose command is lost on the way to the robot.
        control_exception_at: the control tick at which the robot aborts the motion
            with a reflex (``joint_reflex``).
        max_lost_cycles: consecutive cycles without a command that abort the motion;
            None: never (to measure a loop's misses rather than stop at the first burst).

    Attributes:
        commands: the torque commands the robot received in time, (7,) arrays, in order.
        late_commands: commands discarded because their cycle had ended.
        finished: the motion ended with ``motion_finished``.
    """

    def __init__(self, plant: Plant | None = None, q0=None, *, realtime: bool = False,
                 slow_ticks: dict[int, float] | None = None, late_reads: dict[int, float] | None = None,
                 dropped=(), control_exception_at: int | None = None,
                 max_lost_cycles: int | None = MAX_LOST_CYCLES):
        self.plant = plant if plant is not None else Plant.panda()
        if q0 is not None:
            self.plant.reset(q0)
        self.realtime = realtime
        self.slow_ticks = dict(slow_ticks or {})
        self.late_reads = dict(late_reads or {})
        self.dropped = set(dropped)
        self.control_exception_at = control_exception_at
        self.max_lost_cycles = max_lost_cycles
        self.commands: list[np.ndarray] = []
        self.late_commands = 0
        self.finished = False
        self.mode = RobotMode.Idle
        self.errors: set[str] = set()
        self.collision_behavior = None
        self.set_load(0.0, (0.0, 0.0, 0.0), np.zeros(9))
        self._reset_session()

    def serve(self, address: str) -> "Simulator":
        """Make this simulator the robot at ``address``; returns it."""
        _SERVERS[address] = self
        return self

    # robot time and the controller's clock
    def _reset_session(self) -> None:
        self._cycle = 0  # the cycle of the newest state sent
        self._read_cycle: int | None = None  # the cycle of the last read
        self._reads = 0
        self._virtual = 0.0
        self._stall = 0.0  # the slow tick's extra time, passed once the clock is read
        self._origin = time.perf_counter()
        self._received: np.ndarray | None = None  # the command for the current cycle
        self._held = np.zeros(7)  # the command applied when a cycle receives none
        self._last_received = np.zeros(7)
        self._last_received_cycle = -1  # the motion starts from a zero command
        self._lost = 0
        self._success: deque[bool] = deque(maxlen=_SUCCESS_WINDOW)

    def clock(self) -> float:
        """The controller's time, s: wall time if ``realtime``; else virtual time, the
        start of the cycle last read, plus a slow tick's stall from the second reading
        of the clock in that tick on (the first reading is the controller noting when
        the state arrived)."""
        if self.realtime:
            return time.perf_counter() - self._origin
        now = self._virtual
        self._virtual += self._stall
        self._stall = 0.0
        return now

    # the robot's model
    def set_load(self, mass: float, F_x_Cload, load_inertia) -> None:
        com = np.array(F_x_Cload, dtype=np.float64)
        inertia = np.array(load_inertia, dtype=np.float64)
        if com.shape != (3,) or inertia.shape != (9,):
            raise TypeError("set_load(): a mass, a (3,) centre of mass and a (9,) inertia expected")
        self.load = (float(mass), com, inertia.reshape(3, 3, order="F"))
        model = Plant.panda(payload_frame=_FLANGE, payload_mass=float(mass), payload_com=com,
                            payload_inertia=self.load[2]).model
        self._model, self._data = model, model.createData()
        self._ee = model.getFrameId(_EE)

    def gravity(self, q) -> np.ndarray:
        return pin.computeGeneralizedGravity(self._model, self._data, np.asarray(q, dtype=np.float64)).copy()

    # control cycles
    def _advance_to(self, cycle: int) -> None:
        """Run the cycles up to ``cycle``: each applies the command received for it, or
        holds the previous one; the robot's checks run on every received command."""
        while self._cycle < cycle:
            cmd = self._received
            self._success.append(cmd is not None)
            if cmd is not None:
                self._check(cmd)
                self._held = cmd
                self._lost = 0
            else:
                self._lost += 1
                if self.max_lost_cycles is not None and self._lost >= self.max_lost_cycles:
                    self.errors.add("communication_constraints_violation")
            q, _ = self.plant.state
            self.plant.step(self._held + self.gravity(q))
            self._received = None
            self._cycle += 1

    def _check(self, cmd: np.ndarray) -> None:
        step = MAX_TORQUE_RATE * CYCLE * (self._cycle - self._last_received_cycle)
        if np.any(np.abs(cmd - self._last_received) > step * (1.0 + 1e-9)):
            self.errors.add("controller_torque_discontinuity")
        q, _ = self.plant.state
        if np.any(np.abs(cmd + self.gravity(q)) > self.plant.tau_max * (1.0 + 1e-9)):
            self.errors.add("tau_j_range_violation")
        self._last_received, self._last_received_cycle = cmd, self._cycle

    def _state(self) -> RobotState:
        s = RobotState()
        q, dq = self.plant.measure()
        s.q, s.dq = q.tolist(), dq.tolist()
        s.q_d, s.dq_d = s.q, s.dq
        s.tau_J = self.plant.last_tau_applied.tolist()
        s.tau_J_d = self._held.tolist()
        q_true, _ = self.plant.state
        pin.framesForwardKinematics(self._model, self._data, q_true)
        s.O_T_EE = self._data.oMf[self._ee].homogeneous.flatten(order="F").tolist()
        s.m_load, s.F_x_Cload, s.I_load = self.load[0], self.load[1].tolist(), self.load[2].flatten(order="F").tolist()
        s.control_command_success_rate = sum(self._success) / len(self._success) if self._success else 0.0
        s.robot_mode = self.mode
        s.current_errors = Errors(self.errors)
        s.time = Duration(self._cycle)
        return s

    def _read(self) -> tuple[RobotState, Duration]:
        if self.mode != RobotMode.Move:
            raise ControlException("libfranka: the motion has already ended")
        if self._read_cycle is None:
            cycle = self._cycle
        else:
            if self.realtime:  # wait for the next cycle's state, as the robot sends it
                while self.clock() < (self._read_cycle + 1) * CYCLE:
                    left = (self._read_cycle + 1) * CYCLE - self.clock()
                    if left > 2e-4:
                        time.sleep(left - 2e-4)
            # The newest state: the cycle now running (at least the next one).
            cycle = max(self._read_cycle + 1, int(self.clock() / CYCLE + 1e-9))
            self._advance_to(cycle)
        if self._reads == self.control_exception_at:
            self.errors.add("joint_reflex")
        if self.errors:
            self.mode = RobotMode.Reflex
            raise ControlException(f"libfranka: Motion aborted by reflex! {Errors(self.errors)}")
        previous, self._read_cycle = self._read_cycle, cycle
        if not self.realtime:
            self._virtual = cycle * CYCLE + self.late_reads.get(self._reads, 0.0)
            self._stall = self.slow_ticks.get(self._reads, 0.0)
        self._tick = self._reads
        self._reads += 1
        return self._state(), Duration(0 if previous is None else cycle - previous)

    def _write(self, command: Torques) -> None:
        if self.mode != RobotMode.Move:
            raise ControlException("writeOnce must not be called after the motion has finished.")
        if self._read_cycle is None:
            raise InvalidOperationException("writeOnce before readOnce")
        cmd = np.array(command.tau_J, dtype=np.float64)
        if self.clock() >= (self._read_cycle + 1) * CYCLE:
            self.late_commands += 1
        elif self._tick not in self.dropped:
            self._received = cmd
            self.commands.append(cmd)
        if command.motion_finished:
            # The last command is applied for its cycle, then the robot holds the arm.
            self._advance_to(self._cycle + 1)
            self.mode = RobotMode.Idle
            self.finished = True
        elif not self.realtime and self._received is not None:
            self._advance_to(self._read_cycle + 1)


# -- the client side: pylibfranka's classes ----------------------------------------------------


class Model:
    """The robot's dynamic model (the nominal Panda plus the declared load)."""

    def __init__(self, sim: Simulator):
        self._sim = sim

    def gravity(self, robot_state: RobotState) -> list[float]:
        return self._sim.gravity(robot_state.q).tolist()

    def coriolis(self, robot_state: RobotState) -> list[float]:
        sim, q, dq = self._sim, np.array(robot_state.q), np.array(robot_state.dq)
        return (pin.computeCoriolisMatrix(sim._model, sim._data, q, dq) @ dq).tolist()

    def mass(self, robot_state: RobotState) -> list[float]:
        sim = self._sim
        M = pin.crba(sim._model, sim._data, np.array(robot_state.q))
        M = np.triu(M) + np.triu(M, 1).T
        return M.flatten(order="F").tolist()

    def zero_jacobian(self, robot_state: RobotState) -> list[float]:
        sim = self._sim
        J = pin.computeFrameJacobian(sim._model, sim._data, np.array(robot_state.q), sim._ee,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return J.flatten(order="F").tolist()


class ActiveControlBase:
    """A running torque-control session: ``readOnce`` then ``writeOnce``, once a cycle."""

    def __init__(self, sim: Simulator):
        self._sim = sim

    def readOnce(self) -> tuple[RobotState, Duration]:
        return self._sim._read()

    def writeOnce(self, command: Torques) -> None:
        self._sim._write(command)


class Robot:
    """A connection to the robot at ``robot_ip_address`` (a :class:`Simulator` served there)."""

    def __init__(self, robot_ip_address: str, realtime_config: RealtimeConfig = RealtimeConfig.kEnforce):
        sim = _SERVERS.get(robot_ip_address)
        if sim is None:
            raise NetworkException(f"libfranka: Connection to FCI refused ({robot_ip_address!r}: no simulator served there)")
        self._sim = sim
        self._realtime_config = realtime_config

    def read_once(self) -> RobotState:
        return self._sim._state()

    def load_model(self) -> Model:
        return Model(self._sim)

    def set_collision_behavior(self, lower_torque_thresholds, upper_torque_thresholds,
                               lower_force_thresholds, upper_force_thresholds) -> None:
        self._require_idle("set_collision_behavior")
        self._sim.collision_behavior = tuple(
            list(map(float, x)) for x in
            (lower_torque_thresholds, upper_torque_thresholds, lower_force_thresholds, upper_force_thresholds)
        )

    def set_load(self, load_mass: float, F_x_Cload, load_inertia) -> None:
        self._require_idle("set_load")
        self._sim.set_load(load_mass, F_x_Cload, load_inertia)

    def start_torque_control(self) -> ActiveControlBase:
        sim = self._sim
        if sim.mode == RobotMode.Reflex:
            raise CommandException('libfranka: Move command rejected: command not possible in the current mode ("Reflex")!')
        if sim.mode == RobotMode.Move:
            raise InvalidOperationException("libfranka: a control session is already running")
        sim._reset_session()
        sim.mode = RobotMode.Move
        sim.finished = False
        return ActiveControlBase(sim)

    def stop(self) -> None:
        sim = self._sim
        if sim.mode == RobotMode.Move:
            sim.mode = RobotMode.Idle

    def automatic_error_recovery(self) -> None:
        sim = self._sim
        if sim.mode == RobotMode.Reflex:
            sim.errors.clear()
            sim.mode = RobotMode.Idle

    def _require_idle(self, what: str) -> None:
        if self._sim.mode == RobotMode.Move:
            raise CommandException(f"libfranka: {what} rejected: command not possible in the current mode (\"Move\")!")
