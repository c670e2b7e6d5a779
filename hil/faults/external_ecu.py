"""The C ECU executable as the fault harness's ECU on SocketCAN (``porpoise faults --ecu c-exe``).

The harness's in-process ECU (:class:`~hil.faults.harness.FaultHarness`) is handed each
frame and ticked by the harness. The executable (``firmware/host/porpoise_ecu_node.c``)
reads vcan0 itself and arms no timer (the plant is the time master). To keep the run in
lockstep it is started with ``--status-each-frame``: after each SensorData frame of a run,
answered or refused, it sends an EcuStatus carrying its state. Each cycle the harness waits
for one EcuStatus per SensorData frame the plant put on the wire: the executable writes its
frames in order on one socket, so by then everything it sent for the cycle is on the wire.
What it sent is counted (:attr:`ExternalEcu.on_wire`) as the harness counts its own buses,
so the log is checked against the wire as for the in-process ECU, and its own counters (its
report at STOP) against what the wire delivered to it.

Faults: those that keep one sensor frame per cycle and need no timer
(:data:`EXTERNAL_FAULTS`). A fault that silences the sensor frames is detected by the
ECU's 10 kHz timer, which this lockstep build does not arm; a restart or an actuator fault
acts on the ECU's own bus, which the harness does not hold here.
"""

from __future__ import annotations

import json
import subprocess
import time
from collections import Counter
from pathlib import Path
from typing import Any

import can

from can_dbc import Frame, load_database
from can_dbc.database import message
from firmware_model.supervisor import EcuState
from hil.errors import HilError
from hil.faults.spec import FaultKind, FaultSpec
from hil.frames.run_control import decode_raw

EXTERNAL_FAULTS = frozenset({FaultKind.CORRUPT_CRC, FaultKind.WRONG_DLC,
                             FaultKind.STALE_COUNTER, FaultKind.SENSOR_STUCK,
                             FaultKind.SENSOR_SATURATED, FaultKind.UNKNOWN_ID})
"""Faults the executable runs under (module docstring)."""

SETTLE_TIMEOUT_S = 5.0
EXTERNAL_ECU = "c-exe"
"""``porpoise faults --ecu c-exe``: the harness's ECU is the executable."""


class ExternalEcuError(HilError):
    """The ECU executable cannot run this fault, or stopped answering."""


def check_external(fault: FaultSpec | None, *, interface: str) -> None:
    """Refuse what the executable cannot run under (module docstring).

    Raises
    ------
    ExternalEcuError
        Not on SocketCAN, or a fault outside :data:`EXTERNAL_FAULTS`.
    """
    if interface != "socketcan":
        raise ExternalEcuError(f"--ecu {EXTERNAL_ECU} runs the C ECU executable on SocketCAN: "
                               f"expected --interface socketcan, got {interface}")
    if fault is not None and fault.kind not in EXTERNAL_FAULTS:
        allowed = ", ".join(sorted(k.value for k in EXTERNAL_FAULTS))
        raise ExternalEcuError(f"--ecu {EXTERNAL_ECU} runs {allowed}; {fault.kind.value} needs "
                               "the ECU's timer or its own bus (use --ecu c, the same C "
                               "receive path in-process)")


class ExternalEcu:
    """The executable on ``channel``, and a bus that watches what it sends."""

    def __init__(self, *, channel: str, out_dir: Path) -> None:
        from hil.run.c_ecu_process import c_ecu_executable
        from hil.run.hil_run import wait_ready

        db = load_database()
        self._status = message(db, Frame.ECU_STATUS)
        self._calibration_id = message(db, Frame.CALIBRATION_ID).frame_id
        self._own = {message(db, f).frame_id for f in (Frame.ACTUATOR_CMD, Frame.ECU_STATUS,
                                                        Frame.CALIBRATION_ID)}
        self.on_wire: Counter[int] = Counter()
        self.state = EcuState.INIT
        ready = out_dir / "c-ecu.ready"
        ready.unlink(missing_ok=True)
        self._watch = can.Bus(interface="socketcan", channel=channel)
        self._proc = subprocess.Popen(
            [str(c_ecu_executable()), channel, "--status-each-frame", "--timeout", "60",
             "--ready-file", str(ready)], stdout=subprocess.PIPE, text=True)
        try:
            wait_ready(self._proc, ready, timeout_s=30.0)
        except HilError:
            self.kill()
            raise

    def _next_own(self, what: str) -> can.Message:
        deadline = time.monotonic() + SETTLE_TIMEOUT_S
        while (left := deadline - time.monotonic()) > 0:
            msg = self._watch.recv(left)
            if msg is not None and msg.arbitration_id in self._own and not msg.is_extended_id:
                self.on_wire[msg.arbitration_id] += 1
                return msg
        raise ExternalEcuError(f"the C ECU sent no {what} within {SETTLE_TIMEOUT_S} s")

    def announced(self) -> None:
        """Wait for the CalibrationId that answers a START."""
        while self._next_own("CalibrationId").arbitration_id != self._calibration_id:
            pass

    def settle(self, statuses: int) -> EcuState:
        """Wait for ``statuses`` EcuStatus frames (one per SensorData frame sent); the state
        the last one carries (the previous one when none is due)."""
        seen = 0
        while seen < statuses:
            msg = self._next_own("EcuStatus")
            if msg.arbitration_id == self._status.frame_id:
                seen += 1
                self.state = EcuState(decode_raw(self._status, msg.data)["EcuStatus_State"])
        return self.state

    def stop(self) -> dict[str, Any]:
        """After the harness's STOP: the executable's report (its counters)."""
        try:
            out, _ = self._proc.communicate(timeout=SETTLE_TIMEOUT_S)
        except subprocess.TimeoutExpired as exc:
            self._proc.kill()
            raise ExternalEcuError("the C ECU did not stop after STOP") from exc
        finally:
            self._watch.shutdown()
        return dict(json.loads(out.strip().splitlines()[-1]))

    def kill(self) -> None:
        """Stop the process whatever its state (a run that raised)."""
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()
        self._watch.shutdown()


def accounted(report: dict[str, Any]) -> int:
    """Frames the executable says it handled: answered, refused, ignored, run control, and
    (a scheduled one) the valid VehicleSpeed frames it took in a run."""
    rejected = report["rejected_frames"]
    return (int(report["cycles"]) + sum(int(v) for v in rejected.values())
            + int(report["ignored"]) + int(report["run_controls"])
            + int(report["run_control_rejected"]) + int(report["speed_frames"]))
