"""The ECU's state machine: which samples the controller may use, and when to fail safe.

The supervisor runs beside :func:`firmware_model.controller.fw_step` in the ECU's 10 kHz
task. It sees, per loop cycle, either a received sensor sample or its absence, and after
each step the command and the firmware's internal saturation counter. It holds integer
counters only (as ECU code would) and decides:

=========  ================================================================================
state      actuator behaviour
=========  ================================================================================
INIT       the firmware is warming up after a reset (observer converging): 0 N
RUN        the controller's command
DEGRADED   the controller's command; samples were lost or rejected, or one was implausible
           (then the last command is held and the firmware is not stepped on it)
SAFE       the command ramps to 0 N (the passive suspension) at ``safe_ramp_n`` per cycle
=========  ================================================================================

Transitions (``SupervisorLimits`` holds the numbers; cycles are 100 us loop cycles):

* any state -> DEGRADED: a cycle without a usable sample (lost, rejected by the E2E check,
  out of the sensor's range) -- fault LOST_SAMPLE or IMPLAUSIBLE;
* any state -> SAFE: no usable sample for ``timeout_cycles`` cycles (SENSOR_TIMEOUT); a
  sensor reading stuck at one value for ``stuck_cycles`` (STUCK) or at its range limit for
  ``saturated_cycles`` (SENSOR_SATURATED); the command at the actuator limit for
  ``force_saturated_cycles`` (FORCE_SATURATED); any internal store saturation of the
  firmware, which the offline proof says never happens (INTERNAL);
* DEGRADED -> RUN after ``recover_cycles`` consecutive usable samples;
* SAFE -> INIT after ``safe_recover_cycles`` consecutive usable samples: the ECU resets the
  firmware (:attr:`Supervisor.reset_requested`), which warms up at 0 N and enters RUN
  bumplessly (INIT -> RUN when the firmware's warm-up ends).

SAFE is never left while its cause persists: a stuck or saturated sensor keeps resetting
the count of usable samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum, IntEnum

from firmware_model.errors import FirmwareError


class EcuState(IntEnum):
    """``EcuStatus_State`` values (the DBC's value table)."""

    INIT = 0
    RUN = 1
    DEGRADED = 2
    SAFE = 3


class Fault(IntEnum):
    """``EcuStatus_LastFault`` values (the DBC's value table)."""

    NONE = 0
    LOST_SAMPLE = 1
    SENSOR_TIMEOUT = 2
    IMPLAUSIBLE = 3
    STUCK = 4
    SENSOR_SATURATED = 5
    FORCE_SATURATED = 6
    INTERNAL = 7


class Action(Enum):
    """What the ECU does with a received sample."""

    STEP = "step"  # step the firmware on it and send its command
    HOLD = "hold"  # do not step; send the last command again
    RAMP = "ramp"  # do not step; send the safe ramp towards 0 N


@dataclass(frozen=True)
class SupervisorLimits:
    """Detection and recovery thresholds, in 100 us loop cycles (forces in N counts).

    The stuck and saturation windows are far above what the sensors show in the study's
    scenarios (longest run of equal accelerometer or potentiometer counts: 14 samples;
    the command never reaches the limit), and far below what would harm the car.
    """

    timeout_cycles: int = 5
    stuck_cycles: int = 200
    saturated_cycles: int = 20
    force_saturated_cycles: int = 500
    recover_cycles: int = 100
    safe_recover_cycles: int = 1000
    safe_ramp_n: int = 400
    acc_max: int = 20000
    pot_max: int = 7500
    force_max: int = 20000

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not isinstance(value, int) or value < 1:
                raise FirmwareError(f"SupervisorLimits.{name} must be an integer >= 1, "
                                    f"got {value!r}")


@dataclass
class _Runs:
    """Consecutive-cycle counters."""

    missing: int = 0
    good: int = 0
    stuck_acc: int = 0
    stuck_pot: int = 0
    saturated: int = 0
    force_saturated: int = 0
    last_sample: tuple[int, int] | None = None


@dataclass
class Supervisor:
    """State machine of the ECU (see the module docstring)."""

    limits: SupervisorLimits = field(default_factory=SupervisorLimits)
    state: EcuState = EcuState.INIT
    last_fault: Fault = Fault.NONE
    fault_count: int = 0
    reset_requested: bool = False
    last_command: int = 0
    _runs: _Runs = field(default_factory=_Runs)

    def reset(self) -> None:
        """Power-on / run reset: INIT, counters cleared."""
        self.state, self.last_fault, self.fault_count = EcuState.INIT, Fault.NONE, 0
        self.reset_requested, self.last_command = False, 0
        self._runs = _Runs()

    # -- detections --------------------------------------------------------------------------
    def _detect(self, fault: Fault, target: EcuState) -> None:
        self._runs.good = 0  # recovery counts good samples after the last detection
        if self.state is EcuState.SAFE or self.state is target:
            return
        if target is EcuState.DEGRADED and self.state is EcuState.INIT:
            self.last_fault = fault  # INIT already commands 0 N: stays INIT, fault noted
            return
        self.state, self.last_fault = target, fault
        self.fault_count += 1

    def missed(self, cycles: int = 1, *, fault: Fault = Fault.LOST_SAMPLE) -> None:
        """``cycles`` loop cycles passed without a usable sample."""
        runs = self._runs
        runs.good = 0
        runs.missing += cycles
        if runs.missing >= self.limits.timeout_cycles:
            self._detect(Fault.SENSOR_TIMEOUT, EcuState.SAFE)
        elif cycles > 0:
            self._detect(fault, EcuState.DEGRADED)

    def silent(self, cycles: int) -> None:
        """The ECU's own timer: ``cycles`` timer ticks in a row without an accepted sensor
        frame.

        Called every tick by a timer-driven ECU; acts on the edges only (1 silent cycle:
        DEGRADED, ``timeout_cycles``: SAFE). The missing samples themselves are counted
        when the next frame arrives (:meth:`missed`, from its cycle index)."""
        self._runs.good = 0
        if cycles == self.limits.timeout_cycles:
            self._detect(Fault.SENSOR_TIMEOUT, EcuState.SAFE)
        elif cycles == 1:
            self._detect(Fault.LOST_SAMPLE, EcuState.DEGRADED)

    def frame_error(self) -> None:
        """A sensor frame was rejected (CRC, DLC, repeated or wrong sequence)."""
        self._runs.good = 0
        self._detect(Fault.LOST_SAMPLE, EcuState.DEGRADED)

    def sample(self, acc: int, pot: int) -> Action:
        """A received sample (raw counts): what to do with it."""
        lim, runs = self.limits, self._runs
        if not (-lim.acc_max <= acc <= lim.acc_max and 0 <= pot <= lim.pot_max):
            self.missed(1, fault=Fault.IMPLAUSIBLE)
            return Action.RAMP if self.state is EcuState.SAFE else Action.HOLD
        runs.missing = 0
        last = runs.last_sample
        runs.stuck_acc = runs.stuck_acc + 1 if last is not None and acc == last[0] else 0
        runs.stuck_pot = runs.stuck_pot + 1 if last is not None and pot == last[1] else 0
        stuck = max(runs.stuck_acc, runs.stuck_pot) + 1  # samples of one value in a row
        at_limit = abs(acc) == lim.acc_max or pot in (0, lim.pot_max)
        runs.saturated = runs.saturated + 1 if at_limit else 0
        runs.last_sample = (acc, pot)
        if stuck >= lim.stuck_cycles:
            self._detect(Fault.STUCK, EcuState.SAFE)
        elif runs.saturated >= lim.saturated_cycles:
            self._detect(Fault.SENSOR_SATURATED, EcuState.SAFE)
        plausible = stuck < lim.stuck_cycles and runs.saturated < lim.saturated_cycles
        runs.good = runs.good + 1 if plausible else 0
        return self._recover()

    def _recover(self) -> Action:
        lim, good = self.limits, self._runs.good
        if self.state is EcuState.DEGRADED and good >= lim.recover_cycles:
            self.state = EcuState.RUN
        elif self.state is EcuState.SAFE:
            if good < lim.safe_recover_cycles:
                return Action.RAMP
            self.state, self.reset_requested = EcuState.INIT, True
        return Action.STEP

    def stepped(self, command: int, *, running: bool, internal_saturations: int) -> None:
        """After a firmware step: its command, whether the firmware is out of warm-up, and
        its store-saturation counter (``Diag.STORE_SATURATIONS``)."""
        runs, lim = self._runs, self.limits
        self.last_command = command
        if internal_saturations > 0:
            self._detect(Fault.INTERNAL, EcuState.SAFE)
        runs.force_saturated = runs.force_saturated + 1 if abs(command) >= lim.force_max else 0
        if runs.force_saturated >= lim.force_saturated_cycles:
            self._detect(Fault.FORCE_SATURATED, EcuState.SAFE)
        if self.state is EcuState.INIT and running:
            self.state = EcuState.RUN

    def ramp(self) -> int:
        """The next command of the safe ramp: ``safe_ramp_n`` closer to 0 N."""
        step = self.limits.safe_ramp_n
        u = self.last_command
        self.last_command = u - step if u > step else u + step if u < -step else 0
        return self.last_command

    def firmware_reset_done(self) -> None:
        """The ECU has reset the firmware after a SAFE recovery."""
        self.reset_requested = False
        self._runs = _Runs()
