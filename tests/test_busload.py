"""Worst-case bus load: the stuffing formulas against hand-computed frames, and what they imply.

The generated bus-load tables of ``docs/can.md`` are checked here too; regenerate them with
``PORPOISE_REGEN_GOLDEN=1 .venv/bin/python -m pytest tests/test_dbc.py tests/test_busload.py``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from can_dbc import Frame, busload_report, load_database
from can_dbc.bitrate import parse_bitrate
from can_dbc.busload import (
    DEFAULT_CONFIGS,
    DESIGN_LIMIT_PCT,
    FD_PAYLOAD_LENGTHS,
    BusConfig,
    FrameBits,
    bus_load,
    busload_markdown,
    classical_frame_bits,
    fd_frame_bits,
    fd_payload_length,
    frame_bits,
    frame_load_pct,
)
from can_dbc.errors import BusConfigError

DB = load_database()
REPORT = busload_report(DB)
DOCS = Path(__file__).parent.parent / "docs" / "can.md"
REGEN_ENV = "PORPOISE_REGEN_GOLDEN"
CLASSICAL_1M = BusConfig("c1M", 1_000_000, None, False)
FD_1M_5M = BusConfig("fd5", 1_000_000, 5_000_000, True)


# Hand counts, classical standard frame, s data bytes:
#   stuffed part 34 + 8s (SOF, ID, RTR, IDE, r0, DLC, CRC15 + data), stuff bits
#   floor((33 + 8s)/4), never-stuffed tail 13 (CRC del, ACK, ACK del, EOF 7, intermission 3).
#   s=0: 34 + 8 + 13 = 55;  s=1: 42 + 10 + 13 = 65;  s=6: 82 + 20 + 13 = 115;
#   s=7: 90 + 22 + 13 = 125;  s=8: 98 + 24 + 13 = 135 (= 55 + 10 s for every s).
@pytest.mark.parametrize(("dlc", "bits"), [(0, 55), (1, 65), (6, 115), (7, 125), (8, 135)])
def test_classical_worst_case_bits_by_hand(dlc: int, bits: int) -> None:
    assert classical_frame_bits(dlc) == bits


def test_eight_byte_classical_frame_is_135_bits_including_intermission() -> None:
    assert classical_frame_bits(8) == 135
    assert frame_bits(8, CLASSICAL_1M).time_us(CLASSICAL_1M) == pytest.approx(135.0)
    assert frame_bits(8, DEFAULT_CONFIGS[0]).time_us(DEFAULT_CONFIGS[0]) == pytest.approx(270.0)


# Hand counts, CAN FD standard frame with BRS, s data bytes:
#   nominal 34 = 17 (SOF..BRS) + 4 stuff + 13 (CRC del, ACK, ACK del, EOF 7, IFS 3);
#   data = 5 (ESI, DLC) + 8s + (floor((21 + 8s)/4) - 4) + 4 (stuff count) + CRC + fixed stuff.
#   s=0:  5 + 0 + 1 + 4 + 17 + 6 = 33   (total 67)
#   s=6:  5 + 48 + 13 + 4 + 17 + 6 = 93
#   s=8:  5 + 64 + 17 + 4 + 17 + 6 = 113 (total 147)
#   s=16: 5 + 128 + 33 + 4 + 17 + 6 = 193
#   s=20: 5 + 160 + 41 + 4 + 21 + 7 = 238 (total 272)
#   s=64: 5 + 512 + 129 + 4 + 21 + 7 = 678 (total 712, the Linux kernel's CAN FD maximum)
@pytest.mark.parametrize(
    ("payload", "data_bits"), [(0, 33), (6, 93), (8, 113), (16, 193), (20, 238), (64, 678)]
)
def test_fd_worst_case_bits_by_hand(payload: int, data_bits: int) -> None:
    assert fd_frame_bits(payload) == FrameBits(nominal=34, data=data_bits)


def test_fd_frame_times_by_hand() -> None:
    # 8 bytes at 1M/5M: 34 us + 113 / 5 us = 56.6 us; at 1M/8M: 34 + 14.125 = 48.125 us.
    assert fd_frame_bits(8).time_us(FD_1M_5M) == pytest.approx(56.6)
    assert fd_frame_bits(8).time_us(DEFAULT_CONFIGS[3]) == pytest.approx(48.125)


@pytest.mark.parametrize(
    ("payload", "padded"), [(0, 0), (8, 8), (9, 12), (13, 16), (33, 48), (64, 64)]
)
def test_fd_payload_is_padded_to_a_valid_length(payload: int, padded: int) -> None:
    assert fd_payload_length(payload) == padded
    assert fd_frame_bits(payload) == fd_frame_bits(padded)


@pytest.mark.parametrize("payload", [-1, 65])
def test_fd_payload_out_of_range(payload: int) -> None:
    with pytest.raises(BusConfigError, match=re.escape("expected a CAN FD payload of 0..64 bytes")):
        fd_payload_length(payload)


def test_classical_payload_out_of_range() -> None:
    message = "expected a classical CAN payload of 0..8 bytes, got 9"
    with pytest.raises(BusConfigError, match=re.escape(message)):
        classical_frame_bits(9)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"nominal_bps": 0, "data_bps": None, "fd": False}, "nominal_bps > 0"),
     ({"nominal_bps": 1_000_000, "data_bps": None, "fd": True}, "expected a data_bps for CAN FD"),
     ({"nominal_bps": 1_000_000, "data_bps": 5_000_000, "fd": False}, "data_bps None"),
     ({"nominal_bps": 1_000_000, "data_bps": 500_000, "fd": True}, "data_bps >= nominal_bps")],
)
def test_bus_config_validation(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(BusConfigError, match=re.escape(message)):
        BusConfig("bad", **kwargs)  # type: ignore[arg-type]


def test_default_configs_are_frozen_dataclasses() -> None:
    assert isinstance(DEFAULT_CONFIGS, tuple)
    assert [c.name for c in DEFAULT_CONFIGS] == ["CAN 500k", "CAN 1M", "CAN FD 1M/5M",
                                                "CAN FD 1M/8M"]
    for config in DEFAULT_CONFIGS:
        assert dataclasses.is_dataclass(config)
        with pytest.raises(dataclasses.FrozenInstanceError):
            config.nominal_bps = 1  # type: ignore[misc]


def test_fd_sizes_are_the_dlc_table() -> None:
    assert (*range(9), 12, 16, 20, 24, 32, 48, 64) == FD_PAYLOAD_LENGTHS


# --------------------------------------------------------------------------- the database's load


def test_report_is_plain_data_with_every_frame_and_bus() -> None:
    json.dumps(REPORT)
    assert REPORT["design_limit_pct"] == DESIGN_LIMIT_PCT
    assert REPORT["loop_frames"] == [Frame.SENSOR_DATA, Frame.ACTUATOR_CMD]
    assert list(REPORT["buses"]) == [c.name for c in DEFAULT_CONFIGS]
    for bus in REPORT["buses"].values():
        assert set(bus["frames"]) == {f.value for f in Frame}
        total = sum(f["load_pct"] for f in bus["frames"].values())
        assert bus["total_load_pct"] == pytest.approx(total)


def test_total_load_is_monotone_in_bitrate() -> None:
    rates = (125_000, 250_000, 500_000, 1_000_000)
    classical = [BusConfig(f"{r}", r, None, False) for r in rates]
    fd = [BusConfig(f"{r}", 1_000_000, 8 * r, True) for r in rates]
    for configs in (classical, fd):
        loads = [bus_load(DB, c).total_load_pct for c in configs]
        assert loads == sorted(loads, reverse=True) and len(set(loads)) == len(loads)


def test_fd_is_faster_than_classical_at_the_same_nominal_rate() -> None:
    classical, fd = bus_load(DB, CLASSICAL_1M), bus_load(DB, FD_1M_5M)
    for c, f in zip(classical.frames, fd.frames, strict=True):
        assert f.time_us < c.time_us, c.name
    assert fd.total_load_pct < classical.total_load_pct


def test_the_10_khz_loop_overloads_classical_can() -> None:
    # Two 8-byte frames at 500 kbit/s: 2 * 135 bits * 2 us = 540 us, far beyond 100 us.
    assert 2 * classical_frame_bits(8) / 500_000 * 1e6 == pytest.approx(540.0)
    for name in ("CAN 500k", "CAN 1M"):
        bus = REPORT["buses"][name]
        assert bus["overloaded"] and bus["exceeds_design_limit"]
        assert bus["loop_time_us"] > 100.0
    # This database's loop frames (8 + 6 bytes): 135 + 115 = 250 bits.
    assert REPORT["buses"]["CAN 500k"]["min_loop_cycle_us"] == pytest.approx(500.0)
    assert REPORT["buses"]["CAN 1M"]["min_loop_cycle_us"] == pytest.approx(250.0)


def test_fd_numbers_of_this_database() -> None:
    fd5, fd8 = REPORT["buses"]["CAN FD 1M/5M"], REPORT["buses"]["CAN FD 1M/8M"]
    assert fd5["loop_time_us"] == pytest.approx(56.6 + 52.6)
    assert fd5["overloaded"]
    assert fd8["loop_time_us"] == pytest.approx(48.125 + 45.625)
    # 1M/8M: the loop pair 93.75 % of every 100 us; PlantTruth 4.8125, EcuStatus 0.48125,
    # VehicleSpeed 0.43125, EcuSpeed 0.45625, LaserHeight (5 bytes: 34 nominal bits +
    # 83 data bits, 34 + 83/8 = 44.375 us every 1 ms) 4.4375 % and EcuLaser 0.48125 %:
    # 104.85 %, overloaded; without the laser frames it would be 99.93 %
    laser = fd8["frames"]["LaserHeight"]
    assert (laser["bits"], laser["time_us"], laser["load_pct"]) == \
        (34 + 83, pytest.approx(44.375), pytest.approx(4.4375))
    assert fd8["total_load_pct"] == pytest.approx(
        93.75 + 4.8125 + 0.48125 + 0.43125 + 0.45625 + 4.4375 + 0.48125)
    assert fd8["overloaded"] and fd8["exceeds_design_limit"]
    report = fd8["frames"]["EcuLaser"]
    assert fd8["total_load_pct"] - laser["load_pct"] - report["load_pct"] < 100.0


def test_the_laser_frame_by_hand() -> None:
    """5 bytes every 1 ms: 55 + 10 * 5 = 105 bits classical, 10.5 % of 1 Mbit/s."""
    for name, time_us in (("CAN 500k", 210.0), ("CAN 1M", 105.0), ("CAN FD 1M/5M", 50.6)):
        laser = REPORT["buses"][name]["frames"]["LaserHeight"]
        assert (laser["dlc"], laser["cycle_time_us"], laser["frames_per_s"]) == (5, 1000, 1000)
        assert laser["time_us"] == pytest.approx(time_us)
        assert laser["load_pct"] == pytest.approx(time_us / 10)


def test_min_cycle_at_design_limit_leaves_room_for_the_other_frames() -> None:
    for config in DEFAULT_CONFIGS:
        load = bus_load(DB, config)
        assert load.min_loop_cycle_us_at_design_limit is not None
        at_limit = 100.0 * load.loop_time_us / load.min_loop_cycle_us_at_design_limit
        assert at_limit + load.other_load_pct == pytest.approx(DESIGN_LIMIT_PCT)


def test_event_driven_frames_add_no_periodic_load() -> None:
    for bus in REPORT["buses"].values():
        for name in (Frame.RUN_CONTROL, Frame.CALIBRATION_ID):
            frame = bus["frames"][name]
            assert frame["cycle_time_us"] is None and frame["load_pct"] == 0.0
            assert frame["time_us"] > 0


@given(
    payload=st.integers(0, 8),
    cycle_us=st.floats(1.0, 1e6),
    factor=st.floats(1.0, 1000.0),
    config=st.sampled_from(DEFAULT_CONFIGS),
)
def test_load_is_proportional_to_the_inverse_cycle_time(
    payload: int, cycle_us: float, factor: float, config: BusConfig
) -> None:
    load = frame_load_pct(payload, cycle_us, config)
    assert load * cycle_us == pytest.approx(100.0 * frame_bits(payload, config).time_us(config))
    assert frame_load_pct(payload, cycle_us * factor, config) == pytest.approx(load / factor)


def test_docs_busload_tables_are_current() -> None:
    content = busload_markdown(REPORT)
    text = DOCS.read_text(encoding="utf-8")
    pattern = re.compile(
        r"(<!-- BEGIN generated:busload -->\n).*?(<!-- END generated:busload -->)", re.DOTALL
    )
    assert pattern.search(text), "docs/can.md has no generated:busload markers"
    updated = pattern.sub(lambda m: m.group(1) + content + m.group(2), text)
    if os.environ.get(REGEN_ENV) == "1":
        DOCS.write_text(updated, encoding="utf-8")
        return
    assert updated == text, f"docs/can.md bus-load tables are stale; run {REGEN_ENV}=1 pytest"


# --------------------------------------------------------------------------- bit rates by name


@pytest.mark.parametrize(("spec", "config"), [
    ("500k", DEFAULT_CONFIGS[0]), ("1M", DEFAULT_CONFIGS[1]), ("fd:1M/5M", DEFAULT_CONFIGS[2]),
    ("fd:1M/8M", DEFAULT_CONFIGS[3]), ("1000000", DEFAULT_CONFIGS[1]),
    ("500000", DEFAULT_CONFIGS[0]), ("fd:1000k/8000k", DEFAULT_CONFIGS[3])])
def test_bitrate_names_are_the_default_buses(spec: str, config: BusConfig) -> None:
    assert parse_bitrate(spec) == config


@pytest.mark.parametrize(("spec", "message"), [
    ("1000001", "at most 1M"), ("2M", "at most 1M"), ("fd:2M/8M", "at most 1M"),
    ("1M/5M", "RATE (classical CAN) or fd:NOMINAL/DATA"), ("fd:1M", "fd:NOMINAL/DATA"),
    ("fd:1M/500k", "data_bps >= nominal_bps"), ("fast", "such as 500k"), ("0", "positive"),
    ("0.5", "whole"), ("1G", "such as 500k")])
def test_bad_bitrates_say_what_was_expected(spec: str, message: str) -> None:
    with pytest.raises(BusConfigError, match=re.escape(message)):
        parse_bitrate(spec)


# --------------------------------------------------------------------------- slower loops


def test_the_report_states_the_dbcs_loop_rate() -> None:
    assert REPORT["loop_rate_hz"] == pytest.approx(10_000.0)
    assert busload_report(DB, loop_rate_hz=10_000.0)["buses"] == REPORT["buses"]


# The frames besides the loop on 1 Mbit/s: PlantTruth 13.5 %, EcuStatus 1.35 %, the speed
# schedule's VehicleSpeed 0.95 % and EcuSpeed 1.15 % (counted though sent only when the ECU
# is scheduled: the worst case), LaserHeight 10.5 % and EcuLaser 1.35 % (counted though sent
# only in a laser run): 28.8 %. Within 70 % that leaves 41.2 % for the loop pair's 250 us:
# a cycle of 250 / 0.412 = 606.8 us, 1648 Hz.
OTHERS_1M_PCT = 13.5 + 1.35 + 0.95 + 1.15 + 10.5 + 1.35
FASTEST_1M_HZ = 1e6 * (DESIGN_LIMIT_PCT - OTHERS_1M_PCT) / 100.0 / 250.0


def test_a_1_5_khz_loop_fits_1_mbit_within_the_design_limit_and_2_khz_does_not() -> None:
    bus = busload_report(DB, configs=[CLASSICAL_1M], loop_rate_hz=1500)["buses"]["c1M"]
    # loop pair 250 us every 666.7 us = 37.5 %
    assert bus["total_load_pct"] == pytest.approx(37.5 + OTHERS_1M_PCT)
    assert not bus["exceeds_design_limit"]
    assert bus["frames"]["SensorData"]["cycle_time_us"] == pytest.approx(1e6 / 1500)
    assert bus["frames"]["PlantTruth"]["cycle_time_us"] == 1000  # its own rate
    assert bus["frames"]["LaserHeight"]["cycle_time_us"] == 1000  # its own rate
    two = busload_report(DB, configs=[CLASSICAL_1M], loop_rate_hz=2000)["buses"]["c1M"]
    assert two["total_load_pct"] == pytest.approx(50.0 + OTHERS_1M_PCT)  # 78.8 %
    assert two["exceeds_design_limit"]
    assert REPORT["buses"]["CAN 1M"]["max_loop_rate_hz_at_design_limit"] == \
        pytest.approx(FASTEST_1M_HZ)


@pytest.mark.parametrize("config", DEFAULT_CONFIGS, ids=lambda c: c.name)
def test_the_fastest_loop_within_the_limit_is_exactly_at_the_limit(config: BusConfig) -> None:
    fastest = REPORT["buses"][config.name]["max_loop_rate_hz_at_design_limit"]

    def at(rate: float) -> dict:
        return busload_report(DB, configs=[config], loop_rate_hz=rate)["buses"][config.name]

    assert at(fastest)["total_load_pct"] == pytest.approx(DESIGN_LIMIT_PCT)
    assert not at(fastest * 0.999)["exceeds_design_limit"]
    assert at(fastest * 1.001)["exceeds_design_limit"]


@pytest.mark.parametrize("rate", [0.0, -1.0])
def test_a_loop_rate_must_be_positive(rate: float) -> None:
    with pytest.raises(BusConfigError, match="loop rate > 0"):
        busload_report(DB, loop_rate_hz=rate)
    with pytest.raises(BusConfigError, match="loop cycle > 0"):
        bus_load(DB, CLASSICAL_1M, loop_cycle_us=rate)


# --------------------------------------------------------------------------- porpoise busload


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    from hil.cli import main

    code = main(["busload", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_busload_prints_the_summary_by_default(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _cli(capsys)
    assert code == 0
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)
    assert "the DBC is for CAN 1M" in out and "design limit 70 %" in out
    for config in DEFAULT_CONFIGS:
        line = next(ln for ln in out.splitlines() if ln.startswith(config.name + " "))
        assert f"{REPORT['buses'][config.name]['total_load_pct']:.1f} %" in line


def test_busload_json_is_the_report(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _cli(capsys, "--json")
    rep = json.loads(out)
    assert code == 0 and rep["buses"] == json.loads(json.dumps(REPORT["buses"]))
    assert rep["dbc_bus"] == "CAN 1M" and "check" not in rep


@pytest.mark.parametrize("spec", ["500k", "1M", "fd:1M/5M", "fd:1M/8M"])
def test_the_10_khz_loop_fails_the_check_on_every_bitrate(
        capsys: pytest.CaptureFixture[str], spec: str) -> None:
    code, out, _ = _cli(capsys, "--bitrate", spec, "--check", "--json")
    rep = json.loads(out)
    assert code == 1 and rep["check"] == {"buses": [parse_bitrate(spec).name], "fits": False}


@pytest.mark.parametrize(("argv", "code"), [
    (["--bitrate", "1M", "--loop-rate", "1500"], 0),
    (["--bitrate", "1M", "--loop-rate", "1648"], 0),  # the fastest within 70 %: 1648.0 Hz
    (["--bitrate", "1M", "--loop-rate", "1649"], 1),
    (["--bitrate", "1M", "--loop-rate", "2000"], 1),  # 78.8 % with the laser frames
    (["--bitrate", "1M", "--loop-rate", "1500", "--limit", "66"], 1),  # 66.3 % > 66 %
    (["--bitrate", "1M", "--loop-rate", "1500", "--limit", "67"], 0),
    (["--bitrate", "500k", "--bitrate", "1M", "--loop-rate", "1500"], 1),  # 500k does not
    (["--loop-rate", "1500"], 0),  # the DBC's own bus, CAN 1M
    ([], 1),
])
def test_the_check_exits_1_exactly_when_the_loop_does_not_fit(
        capsys: pytest.CaptureFixture[str], argv: list[str], code: int) -> None:
    got, out, _ = _cli(capsys, *argv, "--check")
    assert got == code
    assert out.rstrip().splitlines()[-1].startswith("check: the loop at ")
    assert ("does NOT fit" in out) is (code == 1)


@pytest.mark.parametrize(("argv", "needle"), [
    (["--bitrate", "2M"], "at most 1M"), (["--loop-rate", "0"], "> 0"),
    (["--limit", "101"], "at most 100"), (["--limit", "x"], "a number")])
def test_bad_busload_options_are_one_line_and_exit_2(
        capsys: pytest.CaptureFixture[str], argv: list[str], needle: str) -> None:
    with pytest.raises(SystemExit) as exit_:
        _cli(capsys, *argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and len(err.strip().splitlines()) == 1 and needle in err


def test_the_help_states_the_default_limit() -> None:
    from hil.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    text = sub.choices["busload"].format_help()  # type: ignore[union-attr]
    assert f"default {DESIGN_LIMIT_PCT:g}" in " ".join(text.split())
