"""The calibration artefact: the firmware's integer coefficients, formats and limits.

:func:`build_calibration` quantises a :class:`~firmware_model.discretise.DiscreteController`
with the formats chosen by :mod:`firmware_model.ranges`. The artefact is versioned JSON
(schema ``porpoise-calibration/1``) with a SHA-256 content hash over its canonical form;
:func:`load_calibration` refuses a file whose hash or schema does not match.
:func:`c_header` renders the same numbers as a C header, as an ECU build would include them.

Integer formats (``fx_i`` fractional bits of state ``i``, ``f_eta`` of the integrator's top
word, and accumulator shifts ``sh``)::

    s_i    = round(x^_i * 2^fx_i)                                           int32
    acc_i  = bias_i + sum_j A_ij s_j + sum_m B_im w_m                        int64
    s_i'   = sat32(rshift_round(acc_i, sh_i))
    eta_hi = rshift_round(eta, ETA_EXTRA_BITS)                              int32
    u      = sat(rshift_round(U0 + sum_i KS_i s_i + KI eta_hi, sh_u), +/-u_lim)  int16
    eta'   = sat(eta + rshift_round(E0 + sum_i CE_i s_i, sh_e), +/-eta_max)     int64

The integrator is itself an accumulator: it is kept in int64 with ``ETA_EXTRA_BITS`` more
fractional bits than its int32 top word, which the multiplier uses. At int32 resolution
alone an integrator increment ``T_s e`` would round to zero for ``|e|`` below about 5 um
(a dead zone); with the extra bits it resolves 1e-18 m.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from firmware_model.cal_layout import (
    C_CHECKS,
    CAL_FORMAT,
    CalLayoutError,
    c_initializer,
    c_typedef,
    table_crc32,
)
from firmware_model.design import ControllerDesign
from firmware_model.discretise import ActuatorSpec, DiscreteController, Discretisation, realise
from firmware_model.errors import FirmwareError
from firmware_model.formats import ETA_EXTRA_BITS, Formats, formats_for, quantised_fields
from plant_sim.sensors import SensorSuite

SCHEMA = "porpoise-calibration/1"


class CalibrationError(FirmwareError):
    """A calibration file is unreadable, of another schema, or fails its content hash."""


def content_hash(content: dict[str, Any]) -> str:
    """SHA-256 of the canonical JSON of an artefact's ``content`` (sorted keys, no spaces)."""
    canonical = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def read_artefact(path: Path, *, schema: str, what: str) -> dict[str, Any]:
    """The JSON object of an artefact file, checked to be of ``schema``.

    Raises
    ------
    CalibrationError
        If the file cannot be read or parsed, or is not an object of ``schema``.
    """
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise CalibrationError(f"cannot read {what} {path}: {exc}") from exc
    if not isinstance(data, dict) or data.get("schema") != schema:
        got = data.get("schema") if isinstance(data, dict) else type(data).__name__
        raise CalibrationError(f"{path}: expected schema {schema!r}, got {got!r}")
    return data


@dataclass(frozen=True)
class Calibration:
    """Everything the firmware needs, as integers (plus the contract with the sensors)."""

    sample_time_s: float
    method: str
    delay: int
    warmup: int
    state_frac_bits: tuple[int, ...]
    eta_frac_bits: int
    obs_shift: tuple[int, ...]
    u_shift: int
    e_shift: int
    a: tuple[tuple[int, ...], ...]
    b: tuple[tuple[int, ...], ...]
    bias: tuple[int, ...]
    ks: tuple[int, ...]
    ki: int
    u0: int
    ce: tuple[int, ...]
    e0: int
    eta_max: int
    u_lim: int
    acc_max: int
    pot_max: int
    sensors: dict[str, float]
    design: dict[str, Any]

    def content(self) -> dict[str, Any]:
        """The hashed content (everything but the hash)."""
        return {"schema": SCHEMA, **asdict(self)}

    @property
    def content_hash(self) -> str:
        """SHA-256 of the canonical JSON of :meth:`content`."""
        return content_hash(self.content())

    @property
    def hash32(self) -> int:
        """The first 32 bits of the content hash (what a CAN identity frame carries)."""
        return int(self.content_hash[:8], 16)

    def c_values(self, *, hash32: int | None = None) -> dict[str, Any]:
        """The fields of the C firmware's ``porpoise_cal_t``
        (:data:`firmware_model.cal_layout.CAL_FIELDS`), ``crc32`` included; ``hash32`` the
        identity it carries (default: this artefact's; a schedule's points carry the
        schedule's, :mod:`firmware_model.schedule_cal`).

        Raises
        ------
        CalibrationError
            If a value does not fit its C field.
        """
        values: dict[str, Any] = {
            "format": CAL_FORMAT, "hash32": self.hash32 if hash32 is None else hash32,
            "warmup": self.warmup,
            "delay": self.delay, "eta_extra": ETA_EXTRA_BITS, "sh_u": self.u_shift,
            "sh_e": self.e_shift, "sh_x": self.obs_shift, "u_lim": self.u_lim,
            "acc_max": self.acc_max, "pot_max": self.pot_max, "ki": self.ki, "ks": self.ks,
            "ce": self.ce, "a": self.a, "b": self.b, "u0": self.u0, "e0": self.e0,
            "eta_max": self.eta_max, "bias": self.bias,
        }
        try:
            values["crc32"] = table_crc32(values)
        except CalLayoutError as exc:
            raise CalibrationError(f"calibration {self.hash32:08x} does not fit the C "
                                   f"firmware: {exc}") from exc
        return values

    @property
    def crc32(self) -> int:
        """The identity the C firmware computes over its tables at init (see
        :mod:`firmware_model.cal_layout`); :attr:`hash32` is the artefact's, on the wire."""
        return int(self.c_values()["crc32"])

    def to_json(self) -> str:
        """Versioned JSON text, with the content hash."""
        return json.dumps({**self.content(), "content_hash": self.content_hash}, indent=1,
                          sort_keys=True) + "\n"

    def effective(self) -> DiscreteController:
        """The float realisation the integers stand for (for the quantisation analysis)."""
        fx = np.array(self.state_frac_bits, dtype=float)
        sh = np.array(self.obs_shift, dtype=float)
        a, b = np.array(self.a, dtype=float), np.array(self.b, dtype=float)
        phi = a * 2.0 ** (fx[None, :] - fx[:, None] - sh[:, None])
        g_in = b * 2.0 ** (-fx - sh)[:, None]
        bias = np.array(self.bias, dtype=float) * 2.0 ** (-fx - sh)
        lsb = self.sensors["force_lsb_n"]
        f_eta = float(self.eta_frac_bits)
        f_eta64 = f_eta + ETA_EXTRA_BITS
        return DiscreteController(
            phi=phi, g_in=g_in, bias=bias,
            k_s=lsb * np.array(self.ks, dtype=float) * 2.0 ** (fx - self.u_shift),
            k_i=lsb * self.ki * 2.0 ** (f_eta - self.u_shift),
            u_star=lsb * self.u0 * 2.0**-self.u_shift,
            ts_ce=np.array(self.ce, dtype=float) * 2.0 ** (fx - self.e_shift - f_eta64),
            eta_bias=self.e0 * 2.0 ** (-self.e_shift - f_eta64),
            force_limit=self.u_lim * lsb, acc_max=float(self.acc_max),
            pot_max=float(self.pot_max), warmup=self.warmup, delay=self.delay,
            ts=self.sample_time_s, bumpless=True,
        )

    def coefficients(self) -> FixedCoefficients:
        """The integer arrays the compiled step takes."""
        i64 = np.int64
        return FixedCoefficients(
            a=np.array(self.a, dtype=i64), b=np.array(self.b, dtype=i64),
            bias=np.array(self.bias, dtype=i64), sh_x=np.array(self.obs_shift, dtype=i64),
            ks=np.array(self.ks, dtype=i64), ki=self.ki, u0=self.u0, sh_u=self.u_shift,
            ce=np.array(self.ce, dtype=i64), e0=self.e0, sh_e=self.e_shift,
            eta_max=self.eta_max, u_lim=self.u_lim, acc_max=self.acc_max,
            pot_max=self.pot_max, warmup=self.warmup, delay=self.delay,
            eta_extra=ETA_EXTRA_BITS,
        )


class FixedCoefficients(NamedTuple):
    """Integer coefficients of the step function (see the module docstring)."""

    a: np.ndarray
    b: np.ndarray
    bias: np.ndarray
    sh_x: np.ndarray
    ks: np.ndarray
    ki: int
    u0: int
    sh_u: int
    ce: np.ndarray
    e0: int
    sh_e: int
    eta_max: int
    u_lim: int
    acc_max: int
    pot_max: int
    warmup: int
    delay: int
    eta_extra: int


def build_calibration(
    dc: DiscreteController, *, sensors: SensorSuite, actuator: ActuatorSpec,
    design_info: dict[str, Any] | None = None, formats: Formats | None = None,
) -> Calibration:
    """Quantise ``dc`` with formats from the range analysis (its own, or ``formats``
    chosen for several realisations at once, :func:`firmware_model.formats.formats_for`).

    Raises
    ------
    CalibrationError
        If ``dc`` does not start as the firmware does (warm-up and bumpless transfer).
    """
    if not dc.bumpless:
        raise CalibrationError("the firmware always enters RUN bumplessly; got a "
                               "realisation with bumpless=False")
    fmt = formats or formats_for([dc], actuator=actuator)
    acc, pot = sensors.accelerometer, sensors.potentiometer
    return Calibration(
        sample_time_s=dc.ts,
        method=str((design_info or {}).get("method", "zoh")), delay=int(dc.delay),
        warmup=int(dc.warmup), **quantised_fields(dc, fmt, actuator=actuator),
        sensors={"acc_lsb_g": acc.lsb_g, "acc_one_g_counts": float(acc.one_g_counts),
                 "pot_lsb_m": pot.lsb_m, "pot_offset_m": pot.mount_offset_m,
                 "force_lsb_n": actuator.lsb_n},
        design=dict(design_info or {}),
    )


def design_info(design: ControllerDesign, *, method: Discretisation) -> dict[str, Any]:
    """Provenance recorded in the artefact: linearisation speed, tunings, method."""
    return {"v_star_mps": design.op.v_star_mps, "method": method.name.lower(),
            "lqi": asdict(design.lqi), "observer": asdict(design.observer)}


def calibrate(design: ControllerDesign, *, sensors: SensorSuite, actuator: ActuatorSpec,
              method: Discretisation = Discretisation.ZOH, ref_raise_m: float = 0.0,
              ) -> Calibration:
    """Design to artefact: discretise, realise on counts, range-analyse and quantise."""
    dc = realise(design, sensors=sensors, actuator=actuator, method=method,
                 ref_raise_m=ref_raise_m)
    return build_calibration(dc, sensors=sensors, actuator=actuator,
                             design_info=design_info(design, method=method))


def load_calibration(path: Path) -> Calibration:
    """Read and verify a calibration file.

    Raises
    ------
    CalibrationError
        If the file cannot be read or parsed, has another schema, lacks fields, or its
        content hash does not match its content.
    """
    data = read_artefact(path, schema=SCHEMA, what="calibration")
    stated = data.pop("content_hash", None)
    data.pop("schema")
    try:
        cal = Calibration(**{k: _tuplify(v) for k, v in data.items()})
    except TypeError as exc:
        raise CalibrationError(f"{path}: fields do not match schema {SCHEMA}: {exc}") from exc
    if stated != cal.content_hash:
        raise CalibrationError(
            f"{path}: content hash mismatch: file says {stated!r}, content gives "
            f"{cal.content_hash!r} (edited by hand or corrupted)"
        )
    return cal


SHIPPED = "calibration.json"
"""The calibration shipped in ``firmware_model/data``, built by ``porpoise calibrate
--sensors acc,pot`` from the study's design; ``tests/test_calibration.py`` fails if the
design no longer produces it."""


def shipped_calibration() -> Calibration:
    """The packaged calibration (what the ECU process loads by default)."""
    from importlib.resources import as_file, files

    with as_file(files("firmware_model") / "data" / SHIPPED) as path:
        return load_calibration(path)


def _tuplify(v: Any) -> Any:
    if isinstance(v, list):
        return tuple(_tuplify(x) for x in v)
    return v


_NAMED = {"format": "PORPOISE_CAL_FORMAT", "hash32": "PORPOISE_CAL_HASH32",
          "crc32": "PORPOISE_CAL_CRC32"}


def c_header(cal: Calibration) -> str:
    """The calibration as a C header: the formats as macros, ``porpoise_cal_t`` (the struct
    the C firmware reads, :mod:`firmware_model.cal_layout`), compile-time checks of the
    formats (``_Static_assert``: C11, active when the including file is compiled as C11 or
    later), and the table itself, defined where ``PORPOISE_CAL_DEFINE`` is set.

    Raises
    ------
    CalibrationError
        If a value does not fit its C field.
    """
    values = cal.c_values()
    lit = {name: v for name, v in values.items() if isinstance(v, int)}
    sh = "".join(f"#define PORPOISE_OBS_SHIFT_{i} {v}\n" for i, v in enumerate(cal.obs_shift))
    lines = [
        "/* Generated by `porpoise calibrate`: do not edit. */",
        f"/* content hash {cal.content_hash} */",
        "#ifndef PORPOISE_CALIBRATION_H", "#define PORPOISE_CALIBRATION_H", "#include <stdint.h>",
        "",
        "/* Identities (docs/firmware.md, \"The C firmware\"). PORPOISE_CAL_HASH32: the first",
        " * 32 bits of the artefact's SHA-256 content hash, the identity on the wire (the",
        " * CalibrationId frame) and in logs. PORPOISE_CAL_CRC32: CRC-32 of this table as the",
        " * target serialises it (every field before crc32, in order, little endian);",
        " * porpoise_cal_check recomputes it at init and the firmware refuses to run on a",
        " * mismatch. */",
        f"#define PORPOISE_CAL_HASH32 0x{cal.hash32:08x}u",
        f"#define PORPOISE_CAL_CRC32 0x{values['crc32']:08x}u",
        f"#define PORPOISE_CAL_FORMAT {CAL_FORMAT}u", "",
        "/* Formats and limits of the step */",
        "#define PORPOISE_N_STATES 4u", "#define PORPOISE_N_INPUTS 4u",
        f"#define PORPOISE_WARMUP {cal.warmup}", f"#define PORPOISE_DELAY {cal.delay}",
        f"#define PORPOISE_U_LIM {cal.u_lim}", f"#define PORPOISE_ETA_MAX {cal.eta_max}LL",
        f"#define PORPOISE_ETA_EXTRA_BITS {ETA_EXTRA_BITS}",
        f"#define PORPOISE_ACC_MAX {cal.acc_max}", f"#define PORPOISE_POT_MAX {cal.pot_max}",
        sh + f"#define PORPOISE_U_SHIFT {cal.u_shift}", f"#define PORPOISE_E_SHIFT {cal.e_shift}",
        f"#define PORPOISE_KI ({lit['ki']})", f"#define PORPOISE_U0 ({cal.u0}LL)",
        f"#define PORPOISE_E0 ({cal.e0}LL)", "",
        *c_typedef(), "",
        "#if defined(__STDC_VERSION__) && (__STDC_VERSION__ >= 201112L) /* C11 */",
        *(f"_Static_assert({cond}, \"{msg}\");" for cond, msg in C_CHECKS),
        "#endif", "",
        "extern const porpoise_cal_t porpoise_calibration;",
        "#ifdef PORPOISE_CAL_DEFINE /* in one translation unit: the table itself */",
        "const porpoise_cal_t porpoise_calibration =",
        *c_initializer(values, names=_NAMED)[:-1], "};", "#endif", "",
        "#endif", "",
    ]
    return "\n".join(lines)
