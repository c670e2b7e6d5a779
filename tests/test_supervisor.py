"""The ECU state machine: every transition, its threshold (dense around each limit), recovery."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_model.errors import FirmwareError
from firmware_model.supervisor import (
    Action,
    EcuState,
    Fault,
    Supervisor,
    SupervisorLimits,
)

LIM = SupervisorLimits()


def _running() -> Supervisor:
    sup = Supervisor()
    sup.stepped(0, running=True, internal_saturations=0)
    assert sup.state is EcuState.RUN
    return sup


def _feed(sup: Supervisor, n: int, start: int = 0) -> Action:
    action = Action.STEP
    for i in range(start, start + n):
        action = sup.sample(*_distinct(i))
        if action is Action.STEP:
            sup.stepped(100, running=True, internal_saturations=0)
    return action


def _distinct(i: int) -> tuple[int, int]:
    return 1000 + (i % 1000), 1000 + ((i * 7) % 1000)


def test_init_until_the_firmware_runs():
    sup = Supervisor()
    assert sup.sample(2000, 3748) is Action.STEP
    sup.stepped(0, running=False, internal_saturations=0)
    assert sup.state is EcuState.INIT
    sup.stepped(0, running=True, internal_saturations=0)
    assert sup.state is EcuState.RUN


@pytest.mark.parametrize("lost", [1, 2, LIM.timeout_cycles - 1])
def test_lost_samples_below_the_timeout_degrade(lost):
    sup = _running()
    sup.missed(lost)
    assert (sup.state, sup.last_fault, sup.fault_count) == (EcuState.DEGRADED,
                                                            Fault.LOST_SAMPLE, 1)


@pytest.mark.parametrize("lost", [LIM.timeout_cycles, LIM.timeout_cycles + 1, 1000])
def test_lost_samples_at_the_timeout_fail_safe(lost):
    sup = _running()
    sup.missed(lost)
    assert (sup.state, sup.last_fault) == (EcuState.SAFE, Fault.SENSOR_TIMEOUT)


def test_the_timer_detects_silence_on_its_edges():
    sup = _running()
    sup.silent(1)
    assert sup.state is EcuState.DEGRADED
    for c in range(2, LIM.timeout_cycles):
        sup.silent(c)
        assert sup.state is EcuState.DEGRADED
    sup.silent(LIM.timeout_cycles)
    assert sup.state is EcuState.SAFE and sup.fault_count == 2


@pytest.mark.parametrize("good", [LIM.recover_cycles - 1, LIM.recover_cycles])
def test_degraded_recovers_after_enough_good_samples(good):
    sup = _running()
    sup.frame_error()
    _feed(sup, good)
    assert sup.state is (EcuState.RUN if good >= LIM.recover_cycles else EcuState.DEGRADED)


@pytest.mark.parametrize("acc,pot", [(20001, 3000), (-20001, 3000), (0, 7501), (0, 65535),
                                     (32767, 0), (-32768, 7500)])
def test_out_of_range_samples_are_held_not_stepped(acc, pot):
    sup = _running()
    sup.last_command = 1234
    assert sup.sample(acc, pot) is Action.HOLD
    assert (sup.state, sup.last_fault) == (EcuState.DEGRADED, Fault.IMPLAUSIBLE)


@pytest.mark.parametrize("acc,pot", [(20000, 3000), (-20000, 3000), (0, 7500), (0, 0)])
def test_range_limits_are_plausible_for_a_while(acc, pot):
    sup = _running()
    for i in range(LIM.saturated_cycles - 1):
        assert sup.sample(acc, pot) is Action.STEP, i
    assert sup.state is EcuState.RUN


@pytest.mark.parametrize("n", [LIM.saturated_cycles - 1, LIM.saturated_cycles])
def test_a_saturated_sensor_fails_safe_at_its_window(n):
    sup = _running()
    for i in range(n):
        sup.sample(20000, 3000 + i)
    assert sup.state is (EcuState.SAFE if n >= LIM.saturated_cycles else EcuState.RUN)


@pytest.mark.parametrize("n", [LIM.stuck_cycles - 1, LIM.stuck_cycles])
@pytest.mark.parametrize("which", ["acc", "pot"])
def test_a_stuck_sensor_fails_safe_at_its_window(n, which):
    sup = _running()
    for i in range(n):
        sup.sample(1500 if which == "acc" else 1000 + i, 3000 if which == "pot" else 1000 + i)
    assert sup.state is (EcuState.SAFE if n >= LIM.stuck_cycles else EcuState.RUN)
    assert sup.last_fault is (Fault.STUCK if n >= LIM.stuck_cycles else Fault.NONE)


def test_alternating_equal_sensors_are_not_stuck():
    sup = _running()
    for i in range(3 * LIM.stuck_cycles):
        sup.sample(1500 if i % 2 else 1000 + i, 3000 if i % 2 == 0 else 1000 + i)
    assert sup.state is EcuState.RUN


@pytest.mark.parametrize("n", [LIM.force_saturated_cycles - 1, LIM.force_saturated_cycles])
def test_a_persistent_force_saturation_fails_safe(n):
    sup = _running()
    for _ in range(n):
        sup.stepped(-LIM.force_max, running=True, internal_saturations=0)
    assert sup.state is (EcuState.SAFE if n >= LIM.force_saturated_cycles else EcuState.RUN)


def test_any_internal_saturation_fails_safe():
    sup = _running()
    sup.stepped(0, running=True, internal_saturations=1)
    assert (sup.state, sup.last_fault) == (EcuState.SAFE, Fault.INTERNAL)


def test_safe_ramps_to_zero_and_recovers_only_through_a_reset():
    sup = _running()
    sup.last_command = 1000
    sup.missed(LIM.timeout_cycles)
    ramp = [sup.ramp() for _ in range(4)]
    assert ramp == [600, 200, 0, 0]
    assert _feed(sup, LIM.safe_recover_cycles - 1) is Action.RAMP
    assert sup.state is EcuState.SAFE and not sup.reset_requested
    assert sup.sample(*_distinct(5000)) is Action.STEP
    assert sup.state is EcuState.INIT and sup.reset_requested
    sup.firmware_reset_done()
    sup.stepped(0, running=False, internal_saturations=0)
    assert sup.state is EcuState.INIT
    sup.stepped(0, running=True, internal_saturations=0)
    assert sup.state is EcuState.RUN


def test_safe_is_not_left_while_the_sensor_stays_stuck():
    sup = _running()
    for _ in range(LIM.stuck_cycles + LIM.safe_recover_cycles + 10):
        sup.sample(1500, 3000)
    assert sup.state is EcuState.SAFE


def test_negative_ramp_reaches_zero():
    sup = Supervisor()
    sup.last_command = -900
    assert [sup.ramp() for _ in range(4)] == [-500, -100, 0, 0]


@pytest.mark.parametrize("field", ["timeout_cycles", "stuck_cycles", "safe_ramp_n"])
@pytest.mark.parametrize("bad", [0, -1, 1.5])
def test_limits_are_validated(field, bad):
    with pytest.raises(FirmwareError, match=field):
        SupervisorLimits(**{field: bad})


events = st.one_of(
    st.tuples(st.just("sample"), st.integers(-40000, 70000), st.integers(-10, 70000)),
    st.tuples(st.just("missed"), st.integers(1, 10), st.just(0)),
    st.tuples(st.just("silent"), st.integers(1, 10), st.just(0)),
    st.tuples(st.just("error"), st.just(0), st.just(0)),
    st.tuples(st.just("step"), st.integers(-30000, 30000), st.integers(0, 1)),
)


@given(st.lists(events, max_size=300))
def test_any_event_sequence_keeps_the_machine_consistent(seq):
    sup = _running()
    for name, a, b in seq:
        was_safe = sup.state is EcuState.SAFE
        if name == "sample":
            action = sup.sample(a, b)
            if sup.reset_requested:
                sup.firmware_reset_done()
            assert action is not Action.STEP or sup.state is not EcuState.SAFE
        elif name == "missed":
            sup.missed(a)
        elif name == "silent":
            sup.silent(a)
        elif name == "error":
            sup.frame_error()
        else:
            sup.stepped(a, running=bool(b), internal_saturations=0)
        assert sup.state in EcuState and sup.last_fault in Fault
        if was_safe:
            assert sup.state in (EcuState.SAFE, EcuState.INIT)  # SAFE is left through a reset


@pytest.mark.parametrize("enter", ["force", "internal", "silent"])
def test_safe_lasts_its_whole_recovery_window_whatever_the_cause(enter):
    sup = _running()
    _feed(sup, 3 * LIM.safe_recover_cycles)  # a long good history must not count
    if enter == "force":
        for _ in range(LIM.force_saturated_cycles):
            sup.stepped(LIM.force_max, running=True, internal_saturations=0)
    elif enter == "internal":
        sup.stepped(0, running=True, internal_saturations=1)
    else:
        for c in range(1, LIM.timeout_cycles + 1):
            sup.silent(c)
    assert sup.state is EcuState.SAFE
    assert _feed(sup, LIM.safe_recover_cycles - 1, start=10_000) is Action.RAMP
    assert sup.state is EcuState.SAFE
    assert sup.sample(*_distinct(20_000)) is Action.STEP and sup.state is EcuState.INIT


def test_degraded_by_the_timer_lasts_its_recovery_window():
    sup = _running()
    _feed(sup, 3 * LIM.recover_cycles)
    sup.silent(1)
    _feed(sup, LIM.recover_cycles - 1, start=5000)
    assert sup.state is EcuState.DEGRADED
    _feed(sup, 1, start=6000)
    assert sup.state is EcuState.RUN


def test_the_compiled_machine_reads_each_limit_where_the_dataclass_has_it():
    from dataclasses import fields

    from firmware_model.supervisor import Limit

    meant = {Limit.TIMEOUT: "timeout_cycles", Limit.STUCK: "stuck_cycles",
             Limit.SATURATED: "saturated_cycles",
             Limit.FORCE_SATURATED: "force_saturated_cycles",
             Limit.RECOVER: "recover_cycles", Limit.SAFE_RECOVER: "safe_recover_cycles",
             Limit.SAFE_RAMP: "safe_ramp_n", Limit.ACC_MAX: "acc_max",
             Limit.POT_MAX: "pot_max", Limit.FORCE_MAX: "force_max"}
    names = [f.name for f in fields(SupervisorLimits)]
    assert sorted(meant.values()) == sorted(names) and len(meant) == len(Limit)
    distinct = SupervisorLimits(**{n: 1000 + i for i, n in enumerate(names)})
    arr = distinct.as_array()
    for member, name in meant.items():
        assert arr[member] == getattr(distinct, name), (member, name)
