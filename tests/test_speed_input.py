"""The scheduled ECU's speed input (firmware_model/speed_input.py): plausibility, timeout,
fallback, at every limit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_model.speed_input import (
    SPEED_MAX_COUNTS,
    SPEED_STEP_MAX_COUNTS,
    SPEED_TIMEOUT_TICKS,
    TICKS_MAX,
    SpeedSlot,
    SpeedVerdict,
    speed_frame,
    speed_reset,
    speed_state,
    speed_tick,
)

FIRST = 10_000  # the shipped schedule's first grid speed (100 km/h)


def _fresh_at(counts: int) -> np.ndarray:
    st_ = speed_state(FIRST)
    assert speed_frame(st_, counts) in (SpeedVerdict.SAME, SpeedVerdict.CHANGED)
    return st_


@pytest.mark.parametrize(("counts", "taken"), [
    (0, True), (SPEED_MAX_COUNTS - 1, True), (SPEED_MAX_COUNTS, True),
    (SPEED_MAX_COUNTS + 1, False), (0xFFFF, False)])
def test_the_first_frame_is_taken_at_any_plausible_speed(counts, taken):
    st_ = speed_state(FIRST)
    verdict = speed_frame(st_, counts)
    assert (verdict != SpeedVerdict.IMPLAUSIBLE) is taken
    assert st_[SpeedSlot.HELD] == (counts if taken else FIRST)
    assert st_[SpeedSlot.IMPLAUSIBLE] == (0 if taken else 1)
    assert st_[SpeedSlot.VALID_SEEN] == int(taken)


@pytest.mark.parametrize("ticks", [0, 1, 2, 3, 4, 10, 23])
@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.parametrize("over", [-1, 0, 1])
def test_the_step_limit_grows_with_the_ticks_since_the_last_valid_frame(ticks, sign, over):
    st_ = _fresh_at(30_000)
    for _ in range(ticks):
        speed_tick(st_)
    limit = SPEED_STEP_MAX_COUNTS * (ticks + 1)
    target = 30_000 + sign * (limit + over)  # within 0..SPEED_MAX_COUNTS for these ticks
    verdict = speed_frame(st_, target)
    refused = over > 0
    assert (verdict == SpeedVerdict.IMPLAUSIBLE) is refused
    assert st_[SpeedSlot.HELD] == (30_000 if refused else target)
    if not refused:
        assert st_[SpeedSlot.TICKS] == 0 and st_[SpeedSlot.STALE] == 0


def test_the_same_speed_is_valid_but_not_a_change():
    st_ = _fresh_at(25_000)
    assert speed_frame(st_, 25_000) == SpeedVerdict.SAME
    assert speed_frame(st_, 25_001) == SpeedVerdict.CHANGED


def test_stale_after_more_than_three_ticks_counted_once_and_fresh_again():
    st_ = _fresh_at(25_000)
    for tick in range(1, 12):
        speed_tick(st_)
        assert st_[SpeedSlot.STALE] == int(tick > SPEED_TIMEOUT_TICKS)
        assert st_[SpeedSlot.TIMEOUTS] == int(tick > SPEED_TIMEOUT_TICKS)
    assert st_[SpeedSlot.HELD] == 25_000  # the fallback: the last valid speed
    assert speed_frame(st_, 25_100) == SpeedVerdict.CHANGED
    assert st_[SpeedSlot.STALE] == 0 and st_[SpeedSlot.TIMEOUTS] == 1
    for _ in range(SPEED_TIMEOUT_TICKS + 1):
        speed_tick(st_)
    assert st_[SpeedSlot.TIMEOUTS] == 2


def test_ticks_saturate():
    st_ = _fresh_at(25_000)
    for _ in range(TICKS_MAX + 10):
        speed_tick(st_)
    assert st_[SpeedSlot.TICKS] == TICKS_MAX


def test_the_reset_holds_the_first_speed_and_clears_everything():
    st_ = _fresh_at(25_000)
    speed_frame(st_, 65_000)
    for _ in range(9):
        speed_tick(st_)
    speed_reset(st_, FIRST)
    assert list(st_) == list(speed_state(FIRST))


_events = st.lists(st.one_of(st.just(-1), st.integers(0, 0xFFFF)), max_size=200)


@given(_events)
def test_the_held_speed_only_moves_by_plausible_steps(events):
    st_ = speed_state(FIRST)
    held, ticks, seen = FIRST, 0, False
    for e in events:
        if e < 0:
            speed_tick(st_)
            ticks = min(ticks + 1, TICKS_MAX)
        else:
            speed_frame(st_, e)
        new = int(st_[SpeedSlot.HELD])
        if new != held or e == held:
            assert new <= SPEED_MAX_COUNTS
            assert not seen or abs(new - held) <= SPEED_STEP_MAX_COUNTS * (ticks + 1)
            if e >= 0:
                ticks, seen = 0, True
        held = new
        assert st_[SpeedSlot.STALE] == int(ticks > SPEED_TIMEOUT_TICKS)
