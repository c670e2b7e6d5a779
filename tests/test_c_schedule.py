"""The C speed schedule (firmware/src/porpoise_sched.c) equals firmware_model/schedule_cal.py
bit for bit: the table at every speed (densely around each grid point and at the uint16
ends), the refusals of a schedule it cannot interpolate, and a controller run while the
speed sweeps across the grid, command and state after every sample."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from schedules import study_schedule, varied_schedule

from firmware.binding import (
    CalibrationRefusedError,
    CController,
    library,
    model_fw_state,
    struct_fields,
)
from firmware.schedule_binding import CSchedule
from firmware_model.cal_layout import flat_fields, table_crc32
from firmware_model.controller import fw_init, fw_step
from firmware_model.schedule_cal import coefficients_at


def _model_fields(sched, v) -> dict[str, list[int]]:
    """The model's table at ``v`` (``coefficients_at``) as ``porpoise_sched_at`` writes it."""
    return flat_fields(sched.table_at(v).c_values(hash32=sched.hash32))


def _speeds(sched) -> list[int]:
    near = {v + d for v in sched.speeds for d in range(-3, 4)}
    return sorted(v for v in near | {0, 1, 0xFFFE, 0xFFFF} if 0 <= v <= 0xFFFF)


@pytest.mark.parametrize("which", ["study", "varied"])
def test_the_c_table_equals_the_model_s_at_and_around_every_grid_speed(which):
    sched = study_schedule() if which == "study" else varied_schedule()
    cs = CSchedule(sched)
    for v in _speeds(sched):
        assert struct_fields(cs.at(v)) == _model_fields(sched, v), v


@settings(max_examples=200, deadline=None)
@given(v=st.integers(0, 0xFFFF))
def test_the_c_table_equals_the_model_s_at_any_speed(v):
    sched = varied_schedule()
    assert struct_fields(CSchedule(sched).at(v)) == _model_fields(sched, v)


def _refused(match, *, speeds=None, points=None):
    sched = study_schedule()
    with pytest.raises(CalibrationRefusedError, match=match):
        CSchedule(speeds=list(speeds or sched.speeds),
                  points=points if points is not None else sched.c_points())


def _with(point, **change):
    values = {**point, **change}
    values["crc32"] = table_crc32(values)
    return values


def test_the_c_check_refuses_what_the_model_refuses():
    pts = study_schedule().c_points()
    _refused("E_SCHED", speeds=[10000], points=pts[:1])
    _refused("E_SCHED", speeds=list(range(17)), points=[pts[0]] * 17)
    _refused("E_SCHED", speeds=[10000, 10000, 30000])
    _refused("E_SCHED", speeds=[30000, 20000, 10000])
    _refused("E_SCHED", points=[pts[0], _with(pts[1], sh_u=pts[1]["sh_u"] - 1), pts[2]])
    _refused("E_SCHED", points=[pts[0], _with(pts[1], hash32=1), pts[2]])
    _refused("E_SCHED", points=[pts[0], pts[1], _with(pts[2], warmup=7)])
    big = (1 << 62) - 1
    _refused("E_SCHED", points=[_with(pts[0], u0=-1), _with(pts[1], u0=big), pts[2]])
    CSchedule(speeds=[1, 2], points=[_with(pts[0], u0=0), _with(pts[1], u0=big)])
    _refused("E_CAL_CRC", points=[pts[0], {**pts[1], "crc32": pts[1]["crc32"] ^ 1}, pts[2]])
    _refused("E_CAL_RANGE", points=[pts[0], pts[1], _with(pts[2], ki=0)])


def _ramp(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Readings and a speed that sweeps 80 -> 320 -> 90 km/h, updated every 100 samples
    (a 100 Hz speed frame): it crosses every grid point twice."""
    rng = np.random.default_rng(seed)
    acc = np.round(rng.normal(0, 3000, n)).astype(int)
    pot = np.round(rng.normal(3748, 1500, n)).astype(int)
    t = np.arange(n) / n
    kmh = np.where(t < 0.5, 80 + 480 * t, 320 - 460 * (t - 0.5))
    speed = np.round(kmh[(np.arange(n) // 100) * 100] * 100).astype(int)
    return acc, pot, speed


@pytest.mark.parametrize("which", ["study", "varied"])
def test_a_controller_run_while_the_speed_sweeps_the_grid_is_bit_identical(which):
    sched = study_schedule() if which == "study" else varied_schedule()
    acc, pot, speed = _ramp(6000, seed=3)
    tables, k0 = sched.tables(), sched.points[0].coefficients()
    cs = CSchedule(sched)
    cs.at(int(speed[0]))
    ctrl = CController(cs.table)
    state, _ = fw_init(sched.points[0])
    k = coefficients_at(tables, int(speed[0]), k0)
    crossings = 0
    for i in range(acc.size):
        if i and speed[i] != speed[i - 1]:
            k = coefficients_at(tables, int(speed[i]), k0)
            cs.at(int(speed[i]))
            crossings += sum((speed[i - 1] < g) != (speed[i] < g) for g in sched.speeds)
        um, uc = fw_step(state, int(acc[i]), int(pot[i]), k), ctrl.step(int(acc[i]),
                                                                         int(pot[i]))
        assert um == uc, f"sample {i}: command {um} (model) vs {uc} (C)"
        assert model_fw_state(state).tolist() == ctrl.state().tolist(), i
    assert crossings == 6


def test_the_working_table_passes_the_calibration_check_at_any_speed():
    cs = CSchedule(varied_schedule())
    for v in (0, 12345, 20000, 29999, 0xFFFF):
        assert library().porpoise_cal_check(ctypes.byref(cs.at(v))) == 0


def test_a_study_point_s_table_is_its_calibration_s_but_for_the_identity():
    sched = study_schedule()
    cs = CSchedule(sched)
    for v, p in zip(sched.speeds, sched.points, strict=True):
        assert struct_fields(cs.at(v)) == flat_fields(p.c_values(hash32=sched.hash32))
        assert struct_fields(cs.at(v))["hash32"] != [p.hash32]


def test_the_compiled_in_schedule_is_the_shipped_one_and_passes_its_check():
    from firmware.schedule_binding import SchedStruct
    from firmware_model.schedule_artefact import shipped_schedule

    shipped = shipped_schedule()
    s = SchedStruct.in_dll(library(), "porpoise_schedule")
    assert library().porpoise_sched_check(ctypes.byref(s)) == 0
    assert s.n == len(shipped.points) and list(s.speed[:s.n]) == list(shipped.speeds)
    for i, values in enumerate(shipped.c_points()):
        assert struct_fields(s.point[i]) == flat_fields(values)


def _wide_schedule():
    """Two points at the ends of the uint16 speeds (the widest interval, 65535 counts),
    ``u0`` and ``bias`` stepping by nearly 2^62 each way (the interpolation's domain), and
    the int32 fields (``lerp32``'s 32-bit path) by up to their widest, 2^32 - 1, each way
    and by 0, 1 and -1."""
    from dataclasses import replace

    from firmware_model.schedule_cal import ScheduledCalibration

    pts = study_schedule().points
    big = (1 << 62) - 1
    top, bottom = (1 << 31) - 1, -(1 << 31)
    a_lo = ((bottom, top, 5, -5), (0, 1, -1, top), (bottom, 0, top, -top), (7, 7, -7, -7))
    a_hi = ((top, bottom, 5, -4), (1, 0, top, -1), (bottom + 1, bottom, 0, top), (6, 8, -8, -6))
    lo = replace(pts[0], u0=-(1 << 61), bias=(1 << 61, -(1 << 61), 7, -7), ki=bottom,
                 ks=(top, bottom, 0, 3), ce=(bottom, 1, top, -3), a=a_lo,
                 b=tuple(tuple(reversed(r)) for r in a_lo))
    hi = replace(pts[1], u0=big - (1 << 61), bias=(-(big - (1 << 61)), big - (1 << 61),
                                                    -8, 8), ki=top,
                 ks=(bottom, top, 0, -3), ce=(top, 0, bottom, 3), a=a_hi,
                 b=tuple(tuple(reversed(r)) for r in a_hi))
    return ScheduledCalibration(speeds=(0, 0xFFFF), points=(lo, hi))


@settings(max_examples=200, deadline=None)
@given(v=st.integers(0, 0xFFFF) | st.sampled_from([1, 2, 0x7FFF, 0x8000, 0xFFFE]))
def test_the_c_interpolation_equals_the_model_s_on_the_widest_interval_and_steps(v):
    sched = _wide_schedule()
    assert struct_fields(CSchedule(sched).at(v)) == _model_fields(sched, v)
