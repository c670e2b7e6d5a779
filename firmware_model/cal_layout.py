"""The calibration as the C firmware holds it: ``porpoise_cal_t``, its fields and identity.

One table, :data:`CAL_FIELDS`, defines the C struct that the generated header declares
(:func:`firmware_model.calibration.c_header`), the order in which the target serialises it
for its identity check, and the ctypes mirror the SIL binding fills
(:mod:`firmware.binding`). The identity is a CRC-32 (IEEE 802.3: reflected polynomial
0xEDB88320, start value and final XOR 0xFFFFFFFF, the CRC of :func:`zlib.crc32`) over every
field but the last (``crc32`` itself), in order, each integer in its C width, little endian.
The target computes it over its own tables in ``porpoise_cal_check`` (``firmware/src``) and
refuses to run when it differs from the stored one, so a table that does not match what
the generator wrote (a corrupted flash, a hand edit, a header of another layout) never
runs. Padding is never part of it: the serialisation is field by field.

This module knows nothing of :class:`~firmware_model.calibration.Calibration`: it works on
a mapping of field names to integers (or tuples of them), so that the calibration module
imports it and not the other way round.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum

from firmware_model.errors import FirmwareError

CAL_FORMAT = 1
"""Layout version of ``porpoise_cal_t`` (its first field): the code refuses any other."""


class CalLayoutError(FirmwareError):
    """A calibration value does not fit its field of ``porpoise_cal_t``."""


class CType(Enum):
    """The C integer types of the fields: (struct format, minimum, maximum)."""

    U8 = ("B", 0, 0xFF)
    I16 = ("h", -(1 << 15), (1 << 15) - 1)
    U16 = ("H", 0, 0xFFFF)
    I32 = ("i", -(1 << 31), (1 << 31) - 1)
    U32 = ("I", 0, 0xFFFFFFFF)
    I64 = ("q", -(1 << 63), (1 << 63) - 1)

    @property
    def c_name(self) -> str:
        """``uint8_t``, ``int32_t``, ..."""
        return ("u" if self.name[0] == "U" else "") + f"int{self.name[1:]}_t"


@dataclass(frozen=True)
class CField:
    """One field of ``porpoise_cal_t``: name, type, shape (() for a scalar), meaning."""

    name: str
    ctype: CType
    shape: tuple[int, ...]
    doc: str

    @property
    def count(self) -> int:
        """Number of integers in the field."""
        n = 1
        for d in self.shape:
            n *= d
        return n


CAL_FIELDS: tuple[CField, ...] = (
    CField("format", CType.U32, (), "layout version, PORPOISE_CAL_FORMAT"),
    CField("hash32", CType.U32, (), "artefact identity: SHA-256 content hash, first 32 bits"),
    CField("warmup", CType.U32, (), "samples of warm-up after reset"),
    CField("delay", CType.U8, (), "actuation delay [samples], 0 or 1"),
    CField("eta_extra", CType.U8, (), "fractional bits of the integrator below its top word"),
    CField("sh_u", CType.U8, (), "shift of the command accumulator"),
    CField("sh_e", CType.U8, (), "shift of the integrator increment"),
    CField("sh_x", CType.U8, (4,), "shift of each observer row"),
    CField("u_lim", CType.I16, (), "force command limit [counts]"),
    CField("acc_max", CType.I16, (), "accelerometer range [counts], symmetric"),
    CField("pot_max", CType.U16, (), "potentiometer range [counts], from 0"),
    CField("ki", CType.I32, (), "integral gain (never 0: the preset divides by it)"),
    CField("ks", CType.I32, (4,), "state feedback gains"),
    CField("ce", CType.I32, (4,), "integrator error row"),
    CField("a", CType.I32, (4, 4), "observer state matrix, row-major"),
    CField("b", CType.I32, (4, 4), "observer input matrix (u_act, u_meas, acc, pot)"),
    CField("u0", CType.I64, (), "command offset"),
    CField("e0", CType.I64, (), "integrator error offset"),
    CField("eta_max", CType.I64, (), "integrator bound, a multiple of 2^eta_extra"),
    CField("bias", CType.I64, (4,), "observer offsets"),
    CField("crc32", CType.U32, (), "CRC-32 of every field above, as the target computes it"),
)
"""``porpoise_cal_t``, in declaration order."""

FieldValues = Mapping[str, "int | Sequence[int] | Sequence[Sequence[int]]"]


def _flat(value: object) -> list[int]:
    if isinstance(value, int):
        return [value]
    if isinstance(value, Sequence):
        return [v for item in value for v in _flat(item)]
    return [int(value)]  # type: ignore[call-overload]


def flat_values(values: FieldValues, field: CField) -> list[int]:
    """The integers of ``field`` in ``values``, row-major, checked against its C type.

    Raises
    ------
    CalLayoutError
        If the field is missing, has another number of values, or a value outside its type.
    """
    if field.name not in values:
        raise CalLayoutError(f"porpoise_cal_t.{field.name}: expected a value, got none")
    ints = _flat(values[field.name])
    if len(ints) != field.count:
        raise CalLayoutError(f"porpoise_cal_t.{field.name}: expected {field.count} values, "
                             f"got {len(ints)}")
    _, lo, hi = field.ctype.value
    for v in ints:
        if not lo <= v <= hi:
            raise CalLayoutError(f"porpoise_cal_t.{field.name}: expected {field.ctype.c_name} "
                                 f"({lo}..{hi}), got {v}")
    return ints


def flat_fields(values: FieldValues) -> dict[str, list[int]]:
    """Every field of ``values`` flattened row-major (:func:`flat_values`), by name."""
    return {f.name: flat_values(values, f) for f in CAL_FIELDS}


def serialise(values: FieldValues) -> bytes:
    """Every field but ``crc32``, in order, little endian: what the CRC-32 covers."""
    out = bytearray()
    for field in CAL_FIELDS[:-1]:
        fmt = field.ctype.value[0]
        out += struct.pack(f"<{field.count}{fmt}", *flat_values(values, field))
    return bytes(out)


def table_crc32(values: FieldValues) -> int:
    """The identity the target computes over its tables (see the module docstring)."""
    return zlib.crc32(serialise(values)) & 0xFFFFFFFF


def c_typedef() -> list[str]:
    """The ``porpoise_cal_t`` declaration, one line per field."""
    lines = ["typedef struct {"]
    for f in CAL_FIELDS:
        dims = "".join(f"[{d}]" for d in f.shape)
        lines.append(f"    {f.ctype.c_name} {f.name}{dims}; /* {f.doc} */")
    lines.append("} porpoise_cal_t;")
    return lines


def _literal(v: int, ctype: CType) -> str:
    suffix = {CType.I64: "LL", CType.U32: "u"}.get(ctype, "")
    return f"{v}{suffix}" if v >= 0 else f"({v}{suffix})"


def c_initializer(values: FieldValues, *, names: Mapping[str, str] | None = None
                  ) -> list[str]:
    """The braced initializer of a ``porpoise_cal_t`` holding ``values`` (``crc32``
    included), one line per field (per row of a matrix); a field in ``names`` is written as
    that macro instead of its number (checked against it all the same)."""
    lines = []
    for f in CAL_FIELDS:
        ints = [_literal(v, f.ctype) for v in flat_values(values, f)]
        if names and f.name in names:
            text = names[f.name]
        elif len(f.shape) == 2:
            rows = [ints[i:i + f.shape[1]] for i in range(0, len(ints), f.shape[1])]
            text = "{\n" + ",\n".join("        {" + ", ".join(r) + "}" for r in rows) + "\n    }"
        elif f.shape:
            text = "{" + ", ".join(ints) + "}"
        else:
            text = ints[0]
        lines.append(f"    {text}, /* {f.name} */")
    lines[-1] = lines[-1].replace(", /*", " /*", 1)
    return ["{", *lines, "}"]


_SHIFT_OK = "{0} >= 0 && {0} <= 62"
C_CHECKS: tuple[tuple[str, str], ...] = (
    ("PORPOISE_DELAY == 0 || PORPOISE_DELAY == 1", "PORPOISE_DELAY: expected 0 or 1"),
    ("PORPOISE_WARMUP >= 1 && PORPOISE_WARMUP < 4294967295LL",
     "PORPOISE_WARMUP: expected 1..UINT32_MAX-1 (ticks saturate at UINT32_MAX)"),
    ("PORPOISE_ETA_EXTRA_BITS >= 1 && PORPOISE_ETA_EXTRA_BITS <= 62",
     "PORPOISE_ETA_EXTRA_BITS: expected 1..62"),
    *((_SHIFT_OK.format(f"PORPOISE_OBS_SHIFT_{i}"), f"PORPOISE_OBS_SHIFT_{i}: expected 0..62")
      for i in range(4)),
    (_SHIFT_OK.format("PORPOISE_U_SHIFT"), "PORPOISE_U_SHIFT: expected 0..62"),
    (_SHIFT_OK.format("PORPOISE_E_SHIFT"), "PORPOISE_E_SHIFT: expected 0..62"),
    ("PORPOISE_ETA_MAX > 0 && PORPOISE_ETA_MAX <= (1LL << 62)",
     "PORPOISE_ETA_MAX: expected 1..2^62"),
    ("PORPOISE_ETA_MAX % (1LL << PORPOISE_ETA_EXTRA_BITS) == 0",
     "PORPOISE_ETA_MAX: expected a multiple of 2^PORPOISE_ETA_EXTRA_BITS (the preset scales "
     "the saturated top word)"),
    ("PORPOISE_ETA_MAX / (1LL << PORPOISE_ETA_EXTRA_BITS) <= INT32_MAX",
     "PORPOISE_ETA_MAX: expected a top word within int32"),
    ("PORPOISE_U_LIM >= 1 && PORPOISE_U_LIM <= INT16_MAX",
     "PORPOISE_U_LIM: expected 1..INT16_MAX (the ActuatorCmd Force signal)"),
    ("PORPOISE_ACC_MAX >= 1 && PORPOISE_ACC_MAX <= INT16_MAX",
     "PORPOISE_ACC_MAX: expected 1..INT16_MAX (the SensorData AccelZ signal)"),
    ("PORPOISE_POT_MAX >= 1 && PORPOISE_POT_MAX <= UINT16_MAX",
     "PORPOISE_POT_MAX: expected 1..UINT16_MAX (the SensorData PotPosition signal)"),
    ("PORPOISE_KI != 0", "PORPOISE_KI: expected nonzero (the bumpless preset divides by it)"),
)
"""The formats the C step relies on, checked at compile time (C11 ``_Static_assert``) and
again at run time by ``porpoise_cal_check`` (for a table handed over at run time)."""
