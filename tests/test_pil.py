"""PIL (firmware/pil.py): the C firmware on an emulated Cortex-M4 against the model and the
host build, and the pieces that measure it (the execution log's counts, the call graph's
worst stack), those on synthetic inputs with a known answer."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from firmware.pil import (
    BUDGET_INSTRUCTIONS,
    FRAME_ENTRY,
    Symbol,
    instructions_per_call,
    instructions_per_record,
    per_kind,
)
from firmware.pil_stack import PilError, worst_stack

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "files" / "golden_barcelona.log.gz"


def _line(pc: int) -> str:
    return f"Trace 0: 0x7f0000000000 [00000000/{pc:08x}/00000000/ff200000] fn\n"


def test_instructions_are_counted_from_each_entry_to_the_next(tmp_path):
    fns = {"porpoise_ecu_on_sensor_frame": Symbol("porpoise_ecu_on_sensor_frame", 0x100, 64),
           "porpoise_ecu_reset": Symbol("porpoise_ecu_reset", 0x200, 16),
           "porpoise_sil_ecu_export": Symbol("porpoise_sil_ecu_export", 0x300, 32)}
    pcs = [0x200, 0x202,                    # a reset: 2 instructions
           0x100, 0x104, 0x400, 0x402, 0x108,  # a frame, a helper called from it: 5
           0x300, 0x304, 0x110,                # the harness's export: not the frame's
           0x100, 0x102]                       # a second frame: 2
    log = tmp_path / "exec.log"
    log.write_text("garbage line\n" + "".join(_line(pc) for pc in pcs))
    counts = instructions_per_call(log, fns, {"porpoise_sil_ecu_export"})
    assert counts["porpoise_ecu_on_sensor_frame"] == [5, 2]
    assert counts["porpoise_ecu_reset"] == [2]
    assert counts["porpoise_sil_ecu_export"] == [3]


def test_instructions_are_counted_per_record_between_the_exports(tmp_path):
    """Every firmware instruction between two state exports is the record's, whatever it
    called (here a RunControl record: a frame check, then a reset); the harness's own
    instructions and those before the first export are no record's."""
    fns = {"porpoise_check_loop_frame": Symbol("porpoise_check_loop_frame", 0x100, 64),
           "porpoise_ecu_reset": Symbol("porpoise_ecu_reset", 0x200, 16),
           "porpoise_sil_ecu_export": Symbol("porpoise_sil_ecu_export", 0x300, 32),
           "porpoise_sil_ctrl_export": Symbol("porpoise_sil_ctrl_export", 0x340, 16)}
    harness = {"porpoise_sil_ecu_export", "porpoise_sil_ctrl_export"}
    pcs = [0x200, 0x202,                        # init: before the first cut
           0x300, 0x302,                        # the first export
           0x100, 0x104, 0x400, 0x200, 0x202,   # record 0: check, helper, reset: 5
           0x300, 0x340, 0x344,                 # its exports
           0x100,                               # record 1: 1
           0x300, 0x304]
    log = tmp_path / "exec.log"
    log.write_text("".join(_line(pc) for pc in pcs))
    counts = instructions_per_record(log, fns, harness)
    assert counts == [5, 1]
    kinds = per_kind(np.array([6, 7], np.uint8), counts)
    assert kinds == {"run_control": {"worst": 5, "mean": 5.0, "records": 1},
                     "sensor": {"worst": 1, "mean": 1.0, "records": 1}}
    assert BUDGET_INSTRUCTIONS == 3360  # 20 % of 100 us at 168 MHz


def _ci(name: str, nodes: dict[str, int], edges: list[tuple[str, str]]) -> str:
    out = [f'graph: {{ title: "{name}"']
    out += [f'node: {{ title: "{name}:{fn}" label: "{fn}\\n{name}:1:1\\n{size} bytes '
            f'(static)\\n0 dynamic objects" }}' for fn, size in nodes.items()]
    out += [f'edge: {{ sourcename: "{name}:{a}" targetname: "{b}" label: "x" }}'
            for a, b in edges]
    return "\n".join(out) + "\n}\n"


def test_the_worst_stack_is_the_deepest_chain_of_frames(tmp_path):
    a = tmp_path / "a.ci"
    a.write_text(_ci("a.c", {"porpoise_ecu_on_sensor_frame": 24, "check": 40, "answer": 16},
                     [("porpoise_ecu_on_sensor_frame", "check"),
                      ("porpoise_ecu_on_sensor_frame", "answer"), ("answer", "step")]))
    b = tmp_path / "b.ci"
    b.write_text(_ci("b.c", {"step": 56, "mac": 8}, [("step", "mac"),
                                                      ("step", "__aeabi_ldivmod")]))
    # on_sensor_frame 24 + answer 16 + step 56 + mac 8 (the helper has no frame size): 104
    assert worst_stack([a, b], root=FRAME_ENTRY) == 104


def test_a_recursive_call_graph_has_no_worst_stack(tmp_path):
    a = tmp_path / "a.ci"
    a.write_text(_ci("a.c", {"porpoise_ecu_on_sensor_frame": 8, "f": 8},
                     [("porpoise_ecu_on_sensor_frame", "f"), ("f", "f")]))
    with pytest.raises(PilError, match="recursive at f"):
        worst_stack([a], root=FRAME_ENTRY)


def _tools_or_skip() -> None:
    have = all(shutil.which(t) for t in ("arm-none-eabi-gcc", "qemu-system-arm"))
    if not have and (os.geteuid() != 0 or shutil.which("apt-get") is None):
        pytest.skip("the Cortex-M4 tools are missing and cannot be installed here (not root)")


def test_the_golden_log_on_the_cortex_m4_is_the_model_and_the_host_bit_for_bit():
    from firmware.pil import run_pil

    _tools_or_skip()
    rep = run_pil(GOLDEN, max_frames=1500)
    assert rep.exit_code == 0, rep.notes
    assert rep.frames == 1500 and rep.events >= 1500
    assert rep.mismatches == 0 and rep.mismatches_vs_host == 0 and rep.ok
    assert rep.text_bytes > 1000 and rep.stack_bytes > 0
    assert rep.instructions_per_frame_median is not None
    assert 50 < rep.instructions_per_frame_median <= rep.instructions_per_frame_max
    assert 0 < rep.share_of_period_at_168mhz < 1
    assert rep.scheduled_steps == 12000  # the warm-up and the sweep, on the schedule
    assert rep.instructions_per_sched_at_max is not None
    assert rep.instructions_per_sched_at_max > rep.instructions_per_frame_max  # CRC, copy
    kinds = rep.instructions_per_frame
    assert {"sensor", "speed", "run_control", "tick", "status_tick"} <= set(kinds)
    assert kinds["speed"]["records"] > 100 and kinds["run_control"]["records"] >= 3
    assert rep.worst_frame_instructions == max(
        kinds[k]["worst"] for k in ("sensor", "speed", "run_control", "tick", "status_tick"))
    assert rep.within_budget  # the worst frame of any kind within 3 360 instructions
