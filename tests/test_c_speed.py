"""The C speed input (firmware/src/porpoise_speed.c) equals firmware_model/speed_input.py bit
for bit: the verdict of every frame and the whole state after every call, for drawn sequences
of frames, ticks and resets from drawn states (counters next to their wrap, TICKS next to
its saturation), and at every limit: the plausible maximum, the step limit after 0, 1, 2
and 255 ticks, the saturation of TICKS, the entry into STALE at the 4th tick, the wrap of
the counters."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.binding import StateImportError
from firmware.speed_binding import CSpeed
from firmware_model.speed_input import (
    COUNT_MODULO,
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

H, T, V, S, TO, IM = (SpeedSlot.HELD, SpeedSlot.TICKS, SpeedSlot.VALID_SEEN, SpeedSlot.STALE,
                      SpeedSlot.TIMEOUTS, SpeedSlot.IMPLAUSIBLE)
FIRST = 10_000  # the shipped schedule's first grid speed [counts]


class Pair:
    """The model's state and the C one, driven alike and compared after every call."""

    def __init__(self, initial: int = FIRST, state: np.ndarray | None = None) -> None:
        self.model = speed_state(initial)
        self.c = CSpeed(initial)
        if state is not None:
            self.model[:] = state
            self.c.set_state(state)
        self.check()

    def check(self) -> np.ndarray:
        assert self.c.state().tolist() == self.model.tolist()
        return self.model

    def frame(self, counts: int) -> SpeedVerdict:
        want = speed_frame(self.model, counts)
        got = self.c.frame(counts)
        assert got == want, f"frame {counts}: C {got}, model {want}"
        self.check()
        return SpeedVerdict(got)

    def tick(self, n: int = 1) -> np.ndarray:
        for _ in range(n):
            speed_tick(self.model)
            self.c.tick()
            self.check()
        return self.model

    def reset(self, initial: int) -> None:
        speed_reset(self.model, initial)
        self.c.reset(initial)
        self.check()


def test_the_c_constants_are_the_models():
    from firmware import package_dir

    text = (package_dir("include") / "porpoise_speed.h").read_text()
    for name, value in (("MAX_COUNTS", SPEED_MAX_COUNTS), ("STEP_MAX_COUNTS",
                                                           SPEED_STEP_MAX_COUNTS),
                        ("TIMEOUT_TICKS", SPEED_TIMEOUT_TICKS), ("TICKS_MAX", TICKS_MAX)):
        assert f"#define PORPOISE_SPEED_{name} {value}u" in text
    assert [v.value for v in SpeedVerdict] == [0, 1, 2]
    assert COUNT_MODULO == 1 << 32  # uint32_t


def test_a_reset_holds_the_initial_speed_fresh_with_counters_zero():
    p = Pair(initial=12_345, state=np.array([7, 200, 1, 1, 9, 11]))
    p.reset(23_456)
    assert p.check().tolist() == [23_456, 0, 0, 0, 0, 0]


@pytest.mark.parametrize(("counts", "verdict"), [
    (SPEED_MAX_COUNTS - 1, SpeedVerdict.CHANGED), (SPEED_MAX_COUNTS, SpeedVerdict.CHANGED),
    (SPEED_MAX_COUNTS + 1, SpeedVerdict.IMPLAUSIBLE), (0xFFFF, SpeedVerdict.IMPLAUSIBLE),
    (FIRST, SpeedVerdict.SAME), (0, SpeedVerdict.CHANGED)])
def test_the_first_frame_is_checked_against_the_maximum_only(counts, verdict):
    p = Pair()
    assert p.frame(counts) is verdict
    st_ = p.check()
    if verdict is SpeedVerdict.IMPLAUSIBLE:
        assert st_.tolist() == [FIRST, 0, 0, 0, 0, 1]
    else:
        assert st_.tolist() == [counts, 0, 1, 0, 0, 0]


@pytest.mark.parametrize("counts", [SPEED_MAX_COUNTS - 1, SPEED_MAX_COUNTS, SPEED_MAX_COUNTS + 1])
def test_the_maximum_holds_after_a_valid_frame_too(counts):
    p = Pair()
    p.frame(counts - 200)
    want = SpeedVerdict.IMPLAUSIBLE if counts > SPEED_MAX_COUNTS else SpeedVerdict.CHANGED
    assert p.frame(counts) is want


@pytest.mark.parametrize("ticks", [0, 1, 2, 3, 254, 255, 300])
@pytest.mark.parametrize("over", [-1, 0, 1])
@pytest.mark.parametrize("sign", [1, -1])
def test_the_step_limit_grows_with_the_ticks_since_the_last_valid_frame(ticks, over, sign):
    p = Pair()
    p.frame(20_000)
    p.tick(ticks)
    limit = SPEED_STEP_MAX_COUNTS * (min(ticks, TICKS_MAX) + 1)
    step = sign * min(limit + over, 20_000)  # TICKS 255: 102 400, beyond any uint16 step
    verdict = p.frame(20_000 + step)
    if abs(step) > limit:
        assert verdict is SpeedVerdict.IMPLAUSIBLE
        assert p.check()[H] == 20_000 and p.check()[IM] == 1
        assert p.check()[T] == min(ticks, TICKS_MAX)  # a refused frame is no valid frame
    else:
        assert verdict is SpeedVerdict.CHANGED
        assert p.check()[H] == 20_000 + step and p.check()[T] == 0


@pytest.mark.parametrize("ticks", [0, 1, 2])
@pytest.mark.parametrize("step", [SPEED_STEP_MAX_COUNTS - 1, SPEED_STEP_MAX_COUNTS,
                                  SPEED_STEP_MAX_COUNTS + 1])
def test_steps_of_399_400_401_per_tick(step, ticks):
    p = Pair()
    p.frame(20_000)
    p.tick(ticks)  # TICKS 0, 1, 2 before the frame: it may move 1, 2, 3 times the step
    for sign in (1, -1):
        verdict = p.frame(int(p.check()[H] + sign * step * (ticks + 1)))
        want = SpeedVerdict.IMPLAUSIBLE if step > SPEED_STEP_MAX_COUNTS else SpeedVerdict.CHANGED
        assert verdict is want, sign
        if verdict is SpeedVerdict.CHANGED:
            p.tick(ticks)
    assert p.check()[IM] == (2 if step > SPEED_STEP_MAX_COUNTS else 0)


def test_ticks_saturate_at_255():
    p = Pair()
    p.frame(15_000)
    assert p.tick(TICKS_MAX - 1)[T] == TICKS_MAX - 1
    assert p.tick()[T] == TICKS_MAX
    assert p.tick(10)[T] == TICKS_MAX
    assert p.check()[TO] == 1  # one episode, counted once
    assert p.frame(15_000 + 40_000 - 15_000) is SpeedVerdict.CHANGED  # limit 102 400
    assert p.check()[T] == 0


@pytest.mark.parametrize("first_frame", [True, False])
def test_stale_is_entered_at_the_fourth_tick_and_counted_once_per_episode(first_frame):
    p = Pair()
    if first_frame:
        p.frame(11_000)
    for k in range(1, SPEED_TIMEOUT_TICKS + 1):
        assert p.tick()[S] == 0, k  # 1, 2, 3 ticks: tolerated
    assert p.tick()[[S, TO]].tolist() == [1, 1]  # the 4th: stale
    assert p.tick(20)[[S, TO]].tolist() == [1, 1]
    held = p.check()[H]
    assert p.frame(int(held)) is SpeedVerdict.SAME  # the same speed makes it fresh
    assert p.check()[[S, T, TO]].tolist() == [0, 0, 1]
    p.tick(SPEED_TIMEOUT_TICKS)
    p.frame(int(held) + 1)  # a frame within 30 ms: no episode
    p.tick(SPEED_TIMEOUT_TICKS)
    assert p.check()[[S, TO]].tolist() == [0, 1]
    assert p.tick()[[S, TO]].tolist() == [1, 2]  # a second episode


def test_an_implausible_frame_does_not_end_an_episode():
    p = Pair()
    p.frame(11_000)
    p.tick(4)
    assert p.frame(SPEED_MAX_COUNTS + 1) is SpeedVerdict.IMPLAUSIBLE
    assert p.check()[[S, TO, IM]].tolist() == [1, 1, 1]


@pytest.mark.parametrize("slot", [TO, IM])
def test_the_counters_wrap_at_two_to_the_32(slot):
    state = speed_state(20_000)
    state[V] = 1
    state[slot] = COUNT_MODULO - 1
    p = Pair(state=state)
    if slot == TO:
        p.tick(SPEED_TIMEOUT_TICKS + 1)
    else:
        p.frame(SPEED_MAX_COUNTS + 1)
    assert p.check()[slot] == 0
    if slot == TO:
        p.frame(20_000)
        p.tick(SPEED_TIMEOUT_TICKS + 1)
    else:
        p.frame(0)
    assert p.check()[slot] == 1


def test_a_state_that_does_not_fit_the_c_types_is_refused():
    c = CSpeed(0)
    for bad in ([1 << 16, 0, 0, 0, 0, 0], [0, 256, 0, 0, 0, 0], [0, 0, 0, 0, -1, 0],
                [0, 0, 0, 0, 0, 1 << 32], [0] * 5):
        with pytest.raises(StateImportError):
            c.set_state(np.array(bad))


COUNTER = st.one_of(st.integers(0, 20), st.integers(COUNT_MODULO - 20, COUNT_MODULO - 1),
                    st.integers(0, COUNT_MODULO - 1))
STATE = st.tuples(st.integers(0, 0xFFFF), st.one_of(st.integers(0, 6),
                                                     st.integers(TICKS_MAX - 3, TICKS_MAX),
                                                     st.integers(0, TICKS_MAX)),
                  st.integers(0, 1), st.integers(0, 1), COUNTER, COUNTER)
EDGES = [0, 1, SPEED_MAX_COUNTS - 1, SPEED_MAX_COUNTS, SPEED_MAX_COUNTS + 1, 0xFFFE, 0xFFFF]
STEP = st.one_of(st.integers(-3 * SPEED_STEP_MAX_COUNTS, 3 * SPEED_STEP_MAX_COUNTS),
                 st.sampled_from([d * (SPEED_STEP_MAX_COUNTS * k + e) for d in (-1, 1)
                                  for k in (1, 2, 3, 4) for e in (-1, 0, 1)]))
OP = st.one_of(
    st.tuples(st.just("step"), STEP),  # a frame near the held speed
    st.tuples(st.just("frame"), st.one_of(st.integers(0, 0xFFFF), st.sampled_from(EDGES))),
    st.tuples(st.just("tick"), st.integers(1, 6)),
    st.tuples(st.just("reset"), st.integers(0, 0xFFFF)),
)


@settings(max_examples=300, deadline=None)
@given(state=STATE, ops=st.lists(OP, min_size=1, max_size=60))
def test_drawn_sequences_from_drawn_states_are_the_models(state, ops):
    p = Pair(state=np.array(state, np.int64))
    for op, arg in ops:
        if op == "step":
            p.frame(int(np.clip(p.check()[H] + arg, 0, 0xFFFF)))
        elif op == "frame":
            p.frame(arg)
        elif op == "tick":
            p.tick(arg)
        else:
            p.reset(arg)
