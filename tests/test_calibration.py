"""The calibration artefact: golden file, integrity, C header, agreement with the DBC.

Regenerate the shipped files when the design changes on purpose:
``porpoise calibrate --sensors acc,pot --out firmware_model/data/calibration.json
--header firmware_model/data/porpoise_calibration.h``.
"""

import dataclasses
import json
import subprocess
import zlib
from importlib.resources import files

import numpy as np
import pytest
from design_tolerance import CALIBRATION_COEFFICIENTS, calibration_disagreements

from can_dbc import Frame, load_database
from firmware_model.cal_layout import serialise
from firmware_model.calibration import (
    ETA_EXTRA_BITS,
    CalibrationError,
    c_header,
    calibrate,
    load_calibration,
    shipped_calibration,
)
from firmware_model.design import design
from firmware_model.discretise import ActuatorSpec, realise
from plant_sim.sensors import SensorSuite

DATA = files("firmware_model") / "data"


@pytest.fixture(scope="module")
def fresh():
    return calibrate(design(), sensors=SensorSuite(), actuator=ActuatorSpec())


def test_shipped_calibration_is_what_the_design_produces(fresh):
    shipped = shipped_calibration()
    rest = {k: v for k, v in vars(shipped).items() if k not in CALIBRATION_COEFFICIENTS}
    assert rest == {k: v for k, v in vars(fresh).items() if k not in CALIBRATION_COEFFICIENTS}
    assert calibration_disagreements(shipped, fresh) == [], \
        "design changed: regenerate with `porpoise calibrate --sensors acc,pot` (docstring)"
    assert (DATA / "calibration.json").read_text() == shipped.to_json()
    assert (DATA / "porpoise_calibration.h").read_text() == c_header(shipped)


def test_the_regeneration_check_sees_a_real_design_change():
    from firmware_model.design import DesignInputs, ObserverTuning

    changed = calibrate(design(DesignInputs(observer=ObserverTuning(sigma_pot_m=1.1e-5))),
                        sensors=SensorSuite(), actuator=ActuatorSpec())
    assert calibration_disagreements(shipped_calibration(), changed)


def test_json_round_trip_and_hash(tmp_path, fresh):
    path = tmp_path / "cal.json"
    path.write_text(fresh.to_json())
    again = load_calibration(path)
    assert again == fresh and again.content_hash == fresh.content_hash
    assert len(fresh.content_hash) == 64 and fresh.hash32 == int(fresh.content_hash[:8], 16)


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda d: d["a"][0].__setitem__(0, d["a"][0][0] + 1), "content hash mismatch"),
        (lambda d: d.__setitem__("schema", "porpoise-calibration/0"), "expected schema"),
        (lambda d: d.pop("ki"), "fields do not match"),
        (lambda d: d.__setitem__("extra", 1), "fields do not match"),
    ],
)
def test_tampered_files_are_refused(tmp_path, fresh, edit, needle):
    data = json.loads(fresh.to_json())
    edit(data)
    path = tmp_path / "cal.json"
    path.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match=needle):
        load_calibration(path)


@pytest.mark.parametrize("content", ["", "not json", "[1, 2]", "{}"])
def test_garbage_is_refused_with_the_file_name(tmp_path, content):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(CalibrationError, match=r"bad\.json"):
        load_calibration(path)


def test_effective_coefficients_stand_for_the_float_realisation(fresh):
    dc = realise(design(), sensors=SensorSuite(), actuator=ActuatorSpec())
    eff = fresh.effective()
    fx = np.array(fresh.state_frac_bits, dtype=float)
    sh = np.array(fresh.obs_shift, dtype=float)
    half_lsb = 0.5 * 2.0 ** -(fx[:, None] - fx[None, :] + sh[:, None])  # rounding, exactly
    assert (np.abs(eff.phi - dc.phi) <= half_lsb * (1 + 1e-12)).all()
    np.testing.assert_allclose(eff.k_s, dc.k_s, rtol=1e-6)
    np.testing.assert_allclose(eff.bias, dc.bias, rtol=1e-6, atol=1e-12)
    assert eff.u_star == pytest.approx(dc.u_star, rel=1e-9)
    assert eff.k_i == pytest.approx(dc.k_i, rel=1e-8)


C_FLAGS = ["-Wall", "-Wextra", "-Wconversion", "-Wsign-conversion", "-Werror"]
PRINT_MAIN = """#define PORPOISE_CAL_DEFINE
#include <stdio.h>
#include "porpoise_calibration.h"
int main(void) {
    const porpoise_cal_t *k = &porpoise_calibration;
    printf("%ld %ld %lld %ld %lu %d %lu %lu %u\\n", (long)k->a[0][0], (long)k->ks[3],
           (long long)k->bias[2], (long)PORPOISE_KI, (unsigned long)PORPOISE_CAL_HASH32,
           PORPOISE_ETA_EXTRA_BITS, (unsigned long)k->crc32, (unsigned long)k->hash32,
           (unsigned)k->sh_x[1]);
    return 0;
}
"""


def _compile(tmp_path, header: str, std: str) -> subprocess.CompletedProcess:
    from firmware.build import ensure_compiler

    (tmp_path / "porpoise_calibration.h").write_text(header)
    (tmp_path / "main.c").write_text(PRINT_MAIN)
    return subprocess.run([ensure_compiler(), f"-std={std}", *C_FLAGS, "-o",
                           str(tmp_path / "m"), str(tmp_path / "main.c")],
                          capture_output=True, text=True)


@pytest.mark.parametrize("std", ["c99", "c11"])
def test_c_header_compiles_and_carries_the_same_numbers(tmp_path, fresh, std):
    assert _compile(tmp_path, c_header(fresh), std).returncode == 0
    out = subprocess.run([str(tmp_path / "m")], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == [str(fresh.a[0][0]), str(fresh.ks[3]), str(fresh.bias[2]), str(fresh.ki),
                   str(fresh.hash32), str(ETA_EXTRA_BITS), str(fresh.crc32),
                   str(fresh.hash32), str(fresh.obs_shift[1])]


def test_the_header_states_its_identities_and_every_constant_of_the_step(fresh):
    text = c_header(fresh)
    for line in (f"#define PORPOISE_CAL_HASH32 0x{fresh.hash32:08x}u",
                 f"#define PORPOISE_CAL_CRC32 0x{fresh.crc32:08x}u",
                 f"#define PORPOISE_ETA_EXTRA_BITS {ETA_EXTRA_BITS}",
                 f"#define PORPOISE_WARMUP {fresh.warmup}", "#define PORPOISE_CAL_FORMAT 1u"):
        assert line in text.splitlines()
    assert fresh.crc32 == zlib.crc32(serialise(fresh.c_values()))


@pytest.mark.parametrize(
    ("macro", "bad", "message"),
    [("PORPOISE_ETA_EXTRA_BITS", "63", "PORPOISE_ETA_EXTRA_BITS: expected 1..62"),
     ("PORPOISE_ETA_EXTRA_BITS", "0", "PORPOISE_ETA_EXTRA_BITS: expected 1..62"),
     ("PORPOISE_DELAY", "2", "PORPOISE_DELAY: expected 0 or 1"),
     ("PORPOISE_ETA_MAX", "712665996820742145LL", "expected a multiple of 2^"),
     ("PORPOISE_U_LIM", "32768", "PORPOISE_U_LIM: expected 1..INT16_MAX"),
     ("PORPOISE_U_LIM", "0", "PORPOISE_U_LIM: expected 1..INT16_MAX"),
     ("PORPOISE_POT_MAX", "65536", "PORPOISE_POT_MAX: expected 1..UINT16_MAX"),
     ("PORPOISE_KI", "(0)", "PORPOISE_KI: expected nonzero"),
     ("PORPOISE_U_SHIFT", "63", "PORPOISE_U_SHIFT: expected 0..62"),
     ("PORPOISE_OBS_SHIFT_2", "-1", "PORPOISE_OBS_SHIFT_2: expected 0..62"),
     ("PORPOISE_WARMUP", "4294967295", "PORPOISE_WARMUP: expected 1..UINT32_MAX-1")],
)
def test_a_format_the_step_cannot_run_fails_the_c11_build(tmp_path, fresh, macro, bad,
                                                          message):
    """The _Static_asserts (C11) stop the build; a C99 build does not run them."""
    lines = c_header(fresh).splitlines()
    i = next(i for i, line in enumerate(lines) if line.startswith(f"#define {macro} "))
    lines[i] = f"#define {macro} {bad}"
    done = _compile(tmp_path, "\n".join(lines) + "\n", "c11")
    assert done.returncode != 0 and message in done.stderr
    assert _compile(tmp_path, c_header(fresh), "c11").returncode == 0


@pytest.mark.parametrize(("name", "value", "needle"),
                         [("u_lim", 40000, "u_lim: expected int16_t"),
                          ("ki", -(2**31) - 1, "ki: expected int32_t"),
                          ("warmup", -1, "warmup: expected uint32_t")])
def test_a_value_that_does_not_fit_its_c_field_is_refused(fresh, name, value, needle):
    with pytest.raises(CalibrationError, match=needle):
        c_header(dataclasses.replace(fresh, **{name: value}))


def test_dbc_signal_factors_agree_with_the_calibration(fresh):
    db = load_database()
    sensor = db.get_message_by_name(Frame.SENSOR_DATA.value)
    actuator = db.get_message_by_name(Frame.ACTUATOR_CMD.value)
    acc = next(s for s in sensor.signals if "Accel" in s.name)
    pot = next(s for s in sensor.signals if "Pot" in s.name)
    force = next(s for s in actuator.signals if "Force" in s.name)
    assert acc.scale == fresh.sensors["acc_lsb_g"] and acc.unit == "g"
    assert pot.scale == fresh.sensors["pot_lsb_m"] and pot.unit == "m"
    assert force.scale == fresh.sensors["force_lsb_n"] and force.unit == "N"
    assert round(acc.maximum / acc.scale) == fresh.acc_max
    assert round(pot.maximum / pot.scale) == fresh.pot_max
    assert round(force.maximum / force.scale) == fresh.u_lim
