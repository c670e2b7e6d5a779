"""The firmware's step for a controller of any size: state + init/reset/step, integers only.

The quarter car's :func:`firmware_model.controller.fw_step` written for ``n`` states,
``n_u`` actuators, ``n_y`` sensors and one integrator per actuator, on the integer tables
of :func:`firmware_model.mimo.quantise_mimo` (:class:`MimoTables`): the same primitives
(:mod:`firmware_model.fixed`), the same order of every accumulation, so that on the quarter
car's tables it is the quarter car's step bit for bit (``tests/test_mimo_step.py`` runs
both on the shipped calibration). The half car's firmware (:mod:`firmware_model.
half_counts`) runs on it; its C twin is still to come.

Per sample: the sensor counts are clamped to their ranges (counted once in
``diag[INPUT_CLAMPS]``); in RUN each command is ``u0 + ks s + ki (eta >> eta_extra)``
shifted and saturated (each saturated command counted); the observer rows take ``[u_act;
u_meas; y]``; each integrator's increment ``e0 + ce s + er ref`` shifted; an integrator
changes in RUN when its increment is not zero and, for every saturated command, moves it
back inside (the quarter car's rule for one: with nothing saturated it always changes);
saturated at its bound and counted.

The bumpless transfer into RUN solves ``ki eta_hi = -acc`` (``acc`` the command
accumulators before the integral term) by ``PRESET_SWEEPS`` Gauss-Seidel sweeps of rounded
divisions by the diagonal: for one integrator one sweep is the quarter car's single
division exactly; for the half car's diagonally dominant ``ki`` (off-diagonal terms 7 % of
the diagonal's) the first command after warm-up is within a count of 0 N.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from firmware_model.controller import Diag
from firmware_model.fixed import count_up, div_round, mac, rshift_round, sat, sat32, scale_pow2
from plant_sim.jit import jit

PRESET_SWEEPS = 3
"""Gauss-Seidel sweeps of the bumpless preset with more than one integrator."""


class MimoTables(NamedTuple):
    """The integers of :func:`firmware_model.mimo.quantise_mimo` as arrays (int64), with
    the step's limits: ``y_lo``/``y_hi`` the sensor counts' ranges, ``warmup`` samples of
    passive actuators, ``delay`` 0 or 1, ``sweeps`` of the preset."""

    a: np.ndarray  # (n, n)
    b: np.ndarray  # (n, 2 n_u + n_y)
    bias: np.ndarray  # (n,)
    sh_x: np.ndarray  # (n,)
    ks: np.ndarray  # (n_u, n)
    ki: np.ndarray  # (n_u, n_u)
    u0: np.ndarray  # (n_u,)
    sh_u: np.ndarray  # (n_u,)
    ce: np.ndarray  # (n_u, n)
    er: np.ndarray  # (n_u, n_r), n_r 0 or 1
    e0: np.ndarray  # (n_u,)
    sh_e: np.ndarray  # (n_u,)
    eta_max: np.ndarray  # (n_u,)
    eta_extra: int
    u_lim: int
    y_lo: np.ndarray  # (n_y,)
    y_hi: np.ndarray  # (n_y,)
    warmup: int
    delay: int
    sweeps: int


class MimoState(NamedTuple):
    """The step's state, updated in place (int64): ``s`` (n,) observer, ``eta`` (n_u,)
    integrators, ``u_hist`` (2, n_u) the last two commands newest first, ``ticks`` (1,),
    ``diag`` (3,) by :class:`~firmware_model.controller.Diag`; scratch ``work`` (n,),
    ``acc`` (n_u,), ``sat_dir`` (n_u,), ``inc`` (n_u,), ``y`` (n_y,)."""

    s: np.ndarray
    eta: np.ndarray
    u_hist: np.ndarray
    ticks: np.ndarray
    diag: np.ndarray
    work: np.ndarray
    acc: np.ndarray
    sat_dir: np.ndarray
    inc: np.ndarray
    y: np.ndarray


def mimo_tables(fields: dict[str, object], *, warmup: int, delay: int,
                sweeps: int = PRESET_SWEEPS) -> MimoTables:
    """:class:`MimoTables` of :func:`~firmware_model.mimo.quantise_mimo`'s fields."""
    from firmware_model.formats import ETA_EXTRA_BITS

    def arr(name: str) -> np.ndarray:
        return np.ascontiguousarray(np.array(fields[name], dtype=np.int64))

    dims = fields["dims"]
    assert isinstance(dims, dict)
    n_u = int(dims["actuators"])
    lo, hi = arr("lo"), arr("hi")
    er = arr("er").reshape(n_u, -1)
    return MimoTables(a=arr("a"), b=arr("b"), bias=arr("bias"), sh_x=arr("obs_shift"),
                      ks=arr("ks"), ki=arr("ki"), u0=arr("u0"), sh_u=arr("u_shift"),
                      ce=arr("ce"), er=np.ascontiguousarray(er), e0=arr("e0"),
                      sh_e=arr("e_shift"), eta_max=arr("eta_max"), eta_extra=ETA_EXTRA_BITS,
                      u_lim=int(fields["u_lim"]),  # type: ignore[call-overload]
                      y_lo=np.ascontiguousarray(lo[2 * n_u:]),
                      y_hi=np.ascontiguousarray(hi[2 * n_u:]), warmup=warmup, delay=delay,
                      sweeps=1 if n_u == 1 else sweeps)


def mimo_init(k: MimoTables) -> MimoState:
    """A reset state for the tables' dimensions."""
    n, n_u, n_y = k.a.shape[0], k.ks.shape[0], k.y_lo.shape[0]
    z = np.zeros
    return MimoState(s=z(n, np.int64), eta=z(n_u, np.int64), u_hist=z((2, n_u), np.int64),
                     ticks=z(1, np.int64), diag=z(3, np.int64), work=z(n, np.int64),
                     acc=z(n_u, np.int64), sat_dir=z(n_u, np.int64), inc=z(n_u, np.int64),
                     y=z(n_y, np.int64))


@jit
def mimo_reset(st: MimoState) -> None:
    """Back to power-on: estimate at the design point, integrators empty, WARMUP."""
    st.s[:] = 0
    st.eta[:] = 0
    st.u_hist[:, :] = 0
    st.ticks[0] = 0
    st.diag[:] = 0


@jit
def _preset(st: MimoState, k: MimoTables) -> None:
    """The integrators that make the first RUN commands the passive 0 N (module docstring).

    Scaling and overflow: ``acc[j]`` has ``sh_u[j]`` fractional bits and is below ``2^62``
    by the range analysis; each top word ``eta_hi`` has ``f_eta`` fractional bits and is
    saturated at ``eta_max >> eta_extra`` (below ``2^31``), so ``ki * eta_hi`` (int32 by
    int32) is below ``2^62`` and, for two integrators, a row's residual ``-acc - ki eta_hi``
    below ``2^63``; rounded division to nearest (:func:`~firmware_model.fixed.div_round`);
    the top words scaled by ``2^eta_extra`` without shifting a negative value.
    """
    n_u = k.ki.shape[0]
    hi = st.inc  # scratch: the top words
    hi[:] = 0
    for _ in range(k.sweeps):
        for j in range(n_u):
            r = -st.acc[j]
            for m in range(n_u):
                if m != j:
                    r = mac(r, -k.ki[j, m], hi[m])
            bound = k.eta_max[j] >> k.eta_extra  # positive: the shift is exact and defined
            hi[j] = sat(div_round(r, k.ki[j, j]), -bound, bound)
    for m in range(n_u):
        st.eta[m] = scale_pow2(hi[m], k.eta_extra)


@jit
def _commands(st: MimoState, k: MimoTables, u: np.ndarray) -> None:
    """The RUN commands into ``u`` [counts] and each one's saturation direction.

    Scaling and overflow: each accumulator is int64 with ``sh_u[j]`` fractional bits, its
    terms int32 coefficients times int32 states and top words (the range analysis keeps
    the sum below ``2^62``); rounded right shift to nearest; saturated at ``+/-u_lim``.
    """
    n_u, n = k.ks.shape[0], k.ks.shape[1]
    for j in range(n_u):
        acc = k.u0[j]
        for i in range(n):
            acc = mac(acc, k.ks[j, i], st.s[i])
        st.acc[j] = acc
    if st.ticks[0] == k.warmup:  # bumpless transfer into RUN
        _preset(st, k)
    for j in range(n_u):
        acc = st.acc[j]
        for m in range(n_u):
            acc = mac(acc, k.ki[j, m], rshift_round(st.eta[m], k.eta_extra))
        v = rshift_round(acc, k.sh_u[j])
        st.sat_dir[j] = 0
        if v > k.u_lim or v < -k.u_lim:
            st.diag[Diag.OUTPUT_SATURATIONS] = count_up(st.diag[Diag.OUTPUT_SATURATIONS])
            st.sat_dir[j] = 1 if v > 0 else -1
            v = sat(v, -k.u_lim, k.u_lim)
        u[j] = v


@jit
def _observe(st: MimoState, k: MimoTables, u: np.ndarray) -> None:
    """The observer's next state from ``[u_act; u_meas; y]``.

    Scaling and overflow: row ``i`` is an int64 accumulator with ``f_x[i] + sh_x[i]``
    fractional bits of int32 coefficients times int32 states and inputs (below ``2^62`` by
    the range analysis), rounded right by ``sh_x[i]`` and stored saturated to int32
    (counted; the proof says never).
    """
    n, n_u, n_y = k.a.shape[0], k.ks.shape[0], k.y_lo.shape[0]
    for i in range(n):
        acc = k.bias[i]
        for j in range(n):
            acc = mac(acc, k.a[i, j], st.s[j])
        for j in range(n_u):  # the force acting now, then the one the accelerometers felt
            act = u[j] if k.delay == 0 else st.u_hist[0, j]
            acc = mac(acc, k.b[i, j], act)
        for j in range(n_u):
            meas = st.u_hist[0, j] if k.delay == 0 else st.u_hist[1, j]
            acc = mac(acc, k.b[i, n_u + j], meas)
        for j in range(n_y):
            acc = mac(acc, k.b[i, 2 * n_u + j], st.y[j])
        x = rshift_round(acc, k.sh_x[i])
        y = sat32(x)
        if y != x:
            st.diag[Diag.STORE_SATURATIONS] = count_up(st.diag[Diag.STORE_SATURATIONS])
        st.work[i] = y


@jit
def _increments(st: MimoState, k: MimoTables, ref: np.ndarray) -> None:
    """Each integrator's increment (before the state update, as the quarter car's).

    Scaling and overflow: an int64 accumulator with ``f_eta + eta_extra + sh_e``
    fractional bits: ``e0`` plus int32 coefficients times int32 states and the set point's
    count (below ``2^62`` by the range analysis), rounded right by ``sh_e``.
    """
    n = k.ce.shape[1]
    for m in range(k.ce.shape[0]):
        e = k.e0[m]
        for i in range(n):
            e = mac(e, k.ce[m, i], st.s[i])
        for r in range(k.er.shape[1]):
            e = mac(e, k.er[m, r], ref[m])
        st.inc[m] = rshift_round(e, k.sh_e[m])


@jit
def _integrate(st: MimoState, k: MimoTables) -> None:
    """The anti-windup rule and the integrators' saturation (module docstring).

    Scaling and overflow: ``eta`` int64 with ``f_eta + eta_extra`` fractional bits, its
    increment likewise; the sum saturated at ``+/-eta_max`` (below ``2^62``), counted.
    """
    n_u = k.ki.shape[0]
    for m in range(n_u):
        inc = st.inc[m]
        if inc == 0:
            continue
        allowed = True
        for j in range(n_u):
            d = st.sat_dir[j]
            if d != 0:
                unwinds = ((k.ki[j, m] > 0) == (inc > 0) if d < 0
                           else (k.ki[j, m] > 0) == (inc < 0))
                allowed = allowed and unwinds
        if allowed:
            total = st.eta[m] + inc
            clamped = sat(total, -k.eta_max[m], k.eta_max[m])
            if clamped != total:
                st.diag[Diag.STORE_SATURATIONS] = count_up(st.diag[Diag.STORE_SATURATIONS])
            st.eta[m] = clamped


@jit
def mimo_step(st: MimoState, y_counts: np.ndarray, ref: np.ndarray, k: MimoTables,
              u: np.ndarray) -> None:
    """One 100 us sample: raw sensor counts ``y_counts`` (n_y,) and the set points' counts
    ``ref`` (n_u,; unused without a set-point column) in, the commands [counts] into ``u``
    (n_u,), each within ``[-u_lim, u_lim]`` (0 in WARMUP).

    Scaling and overflow: as :func:`firmware_model.controller.fw_step`, row for row; the
    sensor counts clamped to ``[y_lo, y_hi]`` (counted once a sample when any was).
    """
    clamped = False
    for j in range(k.y_lo.shape[0]):
        v = sat(y_counts[j], k.y_lo[j], k.y_hi[j])
        clamped = clamped or v != y_counts[j]
        st.y[j] = v
    if clamped:
        st.diag[Diag.INPUT_CLAMPS] = count_up(st.diag[Diag.INPUT_CLAMPS])
    running = st.ticks[0] >= k.warmup
    u[:] = 0
    st.sat_dir[:] = 0
    if running:
        _commands(st, k, u)
    _increments(st, k, ref)
    _observe(st, k, u)
    for i in range(st.s.shape[0]):
        st.s[i] = st.work[i]
    if running:
        _integrate(st, k)
    for j in range(u.shape[0]):
        st.u_hist[1, j] = st.u_hist[0, j]
        st.u_hist[0, j] = u[j]
    st.ticks[0] = count_up(st.ticks[0])  # saturates: a wrapped count would re-enter warm-up


@jit
def mimo_run(st: MimoState, y_counts: np.ndarray, ref: np.ndarray, k: MimoTables,
             out: np.ndarray) -> None:
    """:func:`mimo_step` over a block of samples (replay, tests): ``y_counts`` (N, n_y),
    ``ref`` (N, n_u), the commands into ``out`` (N, n_u)."""
    for t in range(y_counts.shape[0]):
        mimo_step(st, y_counts[t], ref[t], k, out[t])
