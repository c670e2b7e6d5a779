"""The BENCHMARKS.md rows of the runs over vcan0 (:mod:`hil.bench.bus.vcan`)."""

from __future__ import annotations

from typing import Any

from hil.bench.bus.stall_probe import stall_row
from hil.bench.bus.vcan import C_GOAL
from hil.bench.ecu_compare import ecu_rows, limit_rows


def _rates(values: list[float | None], fmt: str = ".0f") -> str:
    return ", ".join("-" if v is None else f"{v:{fmt}}" for v in values)


def _c_rows(v: dict[str, Any]) -> list[str]:
    """The rows against the C ping-pong (the bus's limit) and make hil's loop phase."""
    logged = v["logged"]
    if v.get("c_ratio") is None:
        return [f"| hil_vs_c_pingpong | not measured | >= {v.get('c_goal', C_GOAL)} | the C "
                f"ping-pong did not run: {v.get('reason') or 'see the VM output'} |"]
    by = v.get("c_by_third") or {}
    rows = [
        f"| hil_vs_c_pingpong | {v['c_ratio']:.2f} | >= {v['c_goal']} | vcan0 in the VM, one "
        f"boot: median of the HIL segments with nothing else on vcan0, each over the mean of "
        f"the C ping-pongs (`firmware/host/porpoise_pingpong.c`, raw AF_CAN) just before "
        f"and after it; every segment's ratio {_rates(v['c_ratios'], '.2f')} "
        f"(beside: {', '.join(v.get('thirds') or [])}); C ping-pong "
        f"{_rates(v['c_pingpong_round_trips_per_s'])} round trips/s |",
        f"| hil_idle_socket_vs_c_pingpong | {_rates([by.get('idle')], '.2f')} | - | the "
        f"segments with a third socket on vcan0 that never reads (the kernel's copy of every "
        f"frame, no process woken) |",
        f"| hil_logger_vs_c_pingpong | {_rates([by.get('logger')], '.2f')} | - | the segments "
        f"with the run's logger (`hil/logger/logger.py`) as the third socket; its CPU to the end "
        f"of each capture {_rates(v.get('logger_cpu_s') or [], '.1f')} s |"]
    if v.get("c_logged_ratio") is not None:
        phases = logged.get("phases_s") or {}
        rows += [
            f"| hil_logged_vs_c_pingpong | {v['c_logged_ratio']:.2f} | >= {v['c_logged_goal']} "
            f"| the logged `porpoise hil` run ({logged['cycles_per_s']:.0f} cycles/s) over the "
            f"C ping-pongs around it; log complete: {logged.get('log_complete')} |",
            f"| make_hil_loop_s | {phases.get('loop', float('nan')):.1f} s | <= 30 s | "
            f"`phases_s.loop` of that run, `make hil`'s default scenario "
            f"({logged['cycles']} cycles); its other phases in the VM: start "
            f"{phases.get('start', float('nan')):.1f} s, after "
            f"{phases.get('after', float('nan')):.1f} s (the co-simulation and plots: `make "
            f"hil` does those on the host) |"]
    return rows


def vcan_rows(v: dict[str, Any]) -> list[str]:
    """The rows of :func:`hil.bench.bus.vcan.bench_hil_vs_pingpong`'s results."""
    if v["ratio"] is None:
        return [f"| hil_vs_pingpong | not measured | >= 0.7 | {v['reason']} |"]
    ratios = [r for r in v["ratios"] if r is not None]
    logged = v["logged"]
    rows = [*_c_rows(v),
        f"| hil_vs_pingpong | {v['ratio']:.2f} | >= 0.7 | the same segments ({len(ratios)}, "
        f"{v['hil_cycles'][0]} cycles each, ECU and plant processes), the median of those with "
        f"nothing else on vcan0, each over the mean of python-can's ping-pongs "
        f"(`hil/bench/bus/pingpong.py`) just before and after it; every segment's ratio "
        f"{_rates(v['ratios'], '.2f')}; HIL "
        f"{_rates(v['hil_cycles_per_s'])} cycles/s; ping-pong "
        f"{_rates(v['pingpong_round_trips_per_s'])} round trips/s |",
    ]
    if v["logged_ratio"] is None:
        rows.append(f"| hil_logged_vs_pingpong | not measured | - | "
                    f"{logged.get('error', 'the run failed')} |")
    else:
        rows.append(
            f"| hil_logged_vs_pingpong | {v['logged_ratio']:.2f} | - | a whole `porpoise hil` "
            f"run after the segments: {logged['cycles_per_s']:.0f} cycles/s "
            f"({logged['cycles']} cycles, bit-identical to the co-simulation: "
            f"{logged['bit_identical_to_cosim']}) with its logger, a third socket "
            f"on vcan0 (docs/hil.md) |")
    rows += ecu_rows(v.get("ecu_sessions"))
    rows.append(stall_row("VM, before the ECU sessions", v.get("vm_stalls")))
    rows += limit_rows(v.get("vm_stalls"), v.get("ecu_sessions"))
    if v.get("cut_off"):
        rows.append(f"| vcan_run | cut off | - | {v['cut_off']}: the rows above hold what it "
                    "measured, the parts not reached say so |")
    return rows
