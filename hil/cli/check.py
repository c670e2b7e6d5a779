"""``porpoise check`` (``make check``): the firmware's offline checks, discretisation,
quantisation, overflow proof, fixed point against float; exit 0 only if all pass
(docs/firmware.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from firmware_model.tuning import SensorSet
from hil.cli.options import add_executor, add_schedule_grid, add_sensors
from hil.cli.output import add_json, emit, progress
from hil.config.half_options import add_quarter_model
from hil.errors import HilError

if TYPE_CHECKING:
    from hil.cli.options import Subparsers

UM_PER_M = 1e6


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``check`` and its options."""
    p = subparsers.add_parser("check", help="offline firmware checks: discretisation, "
                              "quantisation, overflow, fixed vs float (exit 0 only if all pass)")
    p.add_argument("--method", choices=("zoh", "tustin"), default="zoh")
    p.add_argument("--no-sim", action="store_true",
                   help="skip the closed-loop comparison (fixed against float)")
    p.add_argument("--plot", help="write Bode plots of the controller, continuous vs discrete")
    add_schedule_grid(p, help_text=(
        "check the speed schedule designed at these speeds instead: frozen and "
        "varying speed stability and the overflow proof of its fixed-point tables"))
    _add_robust(p)
    add_quarter_model(p)
    add_json(p)
    p.set_defaults(func=_run)


def _add_robust(p: argparse.ArgumentParser) -> None:
    from hil.checks.robust_gate import DEFAULT_SAMPLES, STALL_LIMIT

    g = p.add_argument_group("robustness as a gate, and the sensors checked (docs/laser.md)")
    g.add_argument("--robust", action="store_true",
                   help="instead: the campaign over the gate's scenario mix; exit 1 when the "
                   "stall probability's 95 %% upper bound exceeds --limit")
    g.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                   help=f"with --robust: samples (default {DEFAULT_SAMPLES})")
    add_sensors(g)
    g.add_argument("--limit", type=float, default=STALL_LIMIT,
                   help=f"with --robust: the bound's limit (default {STALL_LIMIT})")
    g.add_argument("--wide", action="store_true", help="with --robust: k_s and k_t at +/-20 %%")
    g.add_argument("--workers", type=int, help="with --robust: processes (default: all cores)")
    add_executor(g)
    g.add_argument("--out", default=None,
                   help="with --robust: the campaign folder (default out/check/robust-SENSORS)")


def _run_robust(args: argparse.Namespace) -> int:
    from firmware_model.tuning import SensorSet
    from hil.campaign.executors import parse_executor
    from hil.checks.robust_gate import gate_text, robust_gate
    from hil.progress import ProgressBar

    if not 0 < args.limit < 1:
        raise HilError(f"--limit must be within 0..1, got {args.limit}")
    sensors = SensorSet(args.sensors)
    executor = parse_executor(args.executor)
    out = Path(args.out or f"out/check/robust-{sensors.value.replace(',', '-')}"
               + ("-wide" if args.wide else ""))
    bar = ProgressBar("robust", args.samples)
    try:
        rep = robust_gate(samples=args.samples, sensors=sensors, out=out, limit=args.limit,
                          wide=args.wide, workers=args.workers,
                          executor=executor, progress=lambda done, total, failed: bar.update(
                              done, total=total, note=f"{failed} failed"))
    finally:
        bar.close()
    emit(rep, as_json=args.json, text=gate_text(rep))
    return 0 if rep["passed"] else 1


def _pass(ok: bool) -> str:
    return "pass" if ok else "FAIL"


def _discretisation_lines(d: dict[str, Any]) -> list[str]:
    return [
        f"discretisation ({d['method']}, Ts = {d['sample_time_s']} s): {_pass(d['passed'])} "
        f"{d['checks']}",
        f"  observer pole error {d['observer_pole_error']:.2e} (tol {d['observer_pole_tolerance']})"
        f", closed-loop pole shift {d['closed_loop_pole_rel_error'] * 100:.1f} % (tol 10 %)",
        f"  delayed loop spectral radius {d['delay_spectral_radius']:.6f}",
    ]


def _overflow_lines(o: dict[str, Any]) -> list[str]:
    lines = [f"overflow: {'proved' if o['proved'] else 'NOT PROVED'}, min headroom "
             f"{o['headroom_bits']} bit(s)"]
    lines += [f"  {v['name']:<36} {v['word_bits']:>2} bit  bound {v['bound']:.3e}  "
              f"headroom {v['headroom_bits']}" for v in o["variables"]]
    return lines


def _part_text(part: dict[str, Any]) -> str:
    return (f"{part['height_deviation_m'] * UM_PER_M:6.2f} <= "
            f"{part['height_bound_m'] * UM_PER_M:6.2f} um, {part['force_deviation_n']:5.2f} <= "
            f"{part['force_bound_n']:5.2f} N")


def _fixed_vs_float_lines(f: dict[str, Any]) -> list[str]:
    diag = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in f["fixed_diagnostics"].items())
    lines = [f"fixed vs float: {_pass(f['passed'])}, steady state "
             f"{f['steady_state_deviation_m'] * UM_PER_M:.2f} um, limit cycle "
             f"{f['limit_cycle_amplitude_m'] * UM_PER_M:.2f} um (float alone "
             f"{f['limit_cycle_amplitude_float_m'] * UM_PER_M:.2f} um), goal 10 um; "
             f"firmware counters: {diag}",
             f"  max height deviation {f['max_deviation_m'] * UM_PER_M:.2f} um, max force "
             f"deviation {f['max_force_deviation_n']:.2f} N; per run, measured <= bound "
             "(rounding: firmware against the float controller on its coefficients, "
             "computed; coefficients: that controller against the float reference, "
             "computed; total: the coefficients' measured deviation + the rounding's bound):"]
    for r in f["scenarios"]:
        lines += [f"  {r['scenario']:<24} total height {r['max_deviation_m'] * UM_PER_M:6.2f} <= "
                  f"{r['height_bound_m'] * UM_PER_M:6.2f} um, force "
                  f"{r['max_force_deviation_n']:5.2f} <= {r['force_bound_n']:5.2f} N"
                  + ("" if r["covered"] else "  NOT COVERED (saturated or clamped)"),
                  f"  {'':<24} rounding {_part_text(r['rounding'])}; coefficients "
                  f"{_part_text(r['coefficients'])}"]
    return lines


def _db_text(db: float | None) -> str:
    return "beyond the scan" if db is None else f"{db:+.1f} dB"


def _margin_lines(m: dict[str, Any]) -> list[str]:
    extra = m["extra_delay_samples"]
    delay = (f"> {m['extra_delay_scan_limit']}" if extra is None
             else f"{extra} samples ({m['extra_delay_s'] * 1e3:.1f} ms)")
    low, high = m["gain_range_db"]
    freq = m["frequency_domain"]
    return [f"margins: {_pass(m['passed'])}, extra actuator delay tolerated {delay}, "
            f"actuator gain {_db_text(low)} .. {_db_text(high)} (sign-off "
            f"+-{m['sign_off']['gain_db']:.0f} dB, >= {m['sign_off']['extra_delay_samples']} "
            "sample)",
            f"  python-control: delay margin {freq['delay_margin_samples']:.1f} samples, "
            f"critical gains {', '.join(f'{g:.4g}' for g in freq['critical_gains'])}; "
            f"agree: {m['checks']['cross_check']}"]


def check_text(rep: dict[str, Any]) -> str:
    """The check report for a person."""
    q = rep["quantisation"]
    lines = [*_discretisation_lines(rep["discretisation"]),
             f"quantisation: {_pass(q['passed'])}, stability margin "
             f"{q['stability_margin']:.3e}, observer pole shift {q['observer_pole_shift']:.2e}",
             *_overflow_lines(rep["overflow"]), *_margin_lines(rep["margins"])]
    if "fixed_vs_float" in rep:
        lines += _fixed_vs_float_lines(rep["fixed_vs_float"])
    lines.append(f"passed: {rep['passed']}")
    return "\n".join(lines)


def _dwell_line(d: dict[str, Any]) -> str:
    worst = max(d["gain_per_periods"], key=lambda g: g["gain"])
    at = " -> ".join(f"{v:.0f}" for v in worst["at_kmh"])
    return (f"speed updates (every 10 ms, at most {d['step_kmh_per_period']:g} km/h per "
            f"period): {_pass(d['stable'])}, largest gain {d['bound']:.7f} ({at} km/h after "
            f"{worst['periods']} period(s); {d['speeds']} speeds every {d['spacing_kmh']:g} "
            f"km/h, basis condition {d['basis_condition']:.1e})")


def schedule_check_text(rep: dict[str, Any]) -> str:
    """The schedule check's report for a person."""
    f = rep["frozen_speed"]
    grid = ", ".join(f"{v:g}" for v in rep["grid_kmh"])
    return "\n".join([
        f"schedule {rep['hash32']} at {grid} km/h",
        f"frozen speed: {_pass(f['stable'])}, worst spectral radius "
        f"{f['worst_spectral_radius']:.7f} at {f['worst_at_kmh']:.0f} km/h "
        f"({len(f['speeds_kmh'])} speeds, quantised tables)",
        f"varying speed: {_pass(f['stable_while_varying'])}, joint spectral radius <= "
        f"{f['switching_bound']:.7f} (norm in the eigenbasis at {f['basis_kmh']:.0f} km/h, "
        f"condition {f['basis_condition']:.1e}); assumes {rep['varying_speed_assumes']}",
        _dwell_line(rep["speed_updates"]),
        *_overflow_lines(rep["overflow"]),
        *(_fixed_vs_float_lines(rep["fixed_vs_float"]) if "fixed_vs_float" in rep else []),
        f"passed: {rep['passed']}",
    ])


def _run_schedule(args: argparse.Namespace, method: Any) -> int:
    from firmware_model.schedule import design_schedule
    from firmware_model.schedule_cal import build_schedule_calibration
    from firmware_model.schedule_checks import schedule_check

    progress(f"designing and quantising the schedule at {args.schedule} km/h")
    schedule = design_schedule(args.schedule, method=method,
                               eps1_scales=args.schedule_eps1_scale)
    sched = build_schedule_calibration(schedule, method=method)
    rep = schedule_check(schedule, sched)
    if not args.no_sim:
        from firmware_model.design import design
        from hil.checks.firmware_checks import fixed_vs_float

        rep["fixed_vs_float"] = fixed_vs_float(design(), sched.points[0], progress=progress,
                                               schedule=sched,
                                               eps1_scales=args.schedule_eps1_scale,
                                               method=method)
        rep["passed"] = bool(rep["passed"] and rep["fixed_vs_float"]["passed"])
    emit(rep, as_json=args.json, text=schedule_check_text(rep))
    return 0 if rep["passed"] else 1


def _run(args: argparse.Namespace) -> int:
    from firmware_model.discretise import Discretisation
    from hil.checks.firmware_checks import run_check

    method = Discretisation.ZOH if args.method == "zoh" else Discretisation.TUSTIN
    if args.robust:
        return _run_robust(args)
    if args.sensors == SensorSet.ACC_POT_LASER.value:
        from hil.checks.laser_check_text import run_laser

        return run_laser(args)
    if args.schedule:
        return _run_schedule(args, method)
    rep = run_check(method=method, with_simulation=not args.no_sim, progress=progress)
    if args.plot:
        from hil.checks.firmware_checks import controller_bode_plot

        rep["plot"] = str(controller_bode_plot(Path(args.plot), method=method))
    emit(rep, as_json=args.json, text=check_text(rep))
    return 0 if rep["passed"] else 1
