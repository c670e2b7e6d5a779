"""The clock, the sleep and the non-blocking read of a compiled realtime loop.

The plant's realtime loop on the raw socket (:mod:`hil.tasks.plant_realtime`) paces itself to
the wall clock and looks for answers without waiting, all in compiled code, as
:mod:`hil.frames.wire` moves frames: LLVM declarations of the C library's symbols, resolved
when the code is loaded (so the compiled functions stay in numba's disk cache).

* :func:`monotonic_ns`: ``clock_gettime(CLOCK_MONOTONIC)`` in nanoseconds, the clock of
  Python's ``time.perf_counter`` and ``time.monotonic`` on Linux (so a Python start time and
  the loop's times compare);
* :func:`sleep_until_ns`: ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)``, a sleep to an
  absolute time (no drift from the time a relative sleep is computed at);
* :func:`wire_poll`: ``recv(fd, buf, len(buf), MSG_DONTWAIT)``, the next frame if one is
  queued, else -1 at once, whatever the socket's ``SO_RCVTIMEO``;
* :func:`wire_spin_read`: :func:`wire_poll` until a frame comes or a timeout passes (the
  ECU's ``--busy-poll``).

The constants are Linux's (``linux/time.h``, ``bits/socket.h``); the loop runs on Linux
only (SocketCAN, ``AF_UNIX`` socket pairs).
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from plant_sim.jit import jit_inline

CLOCK_MONOTONIC = 1
"""``linux/time.h``."""
TIMER_ABSTIME = 1
"""``clock_nanosleep``'s flag: the time is absolute."""
MSG_DONTWAIT = 0x40
"""``recv``'s flag: do not block."""
NS_PER_S = 1_000_000_000

_I32, _I64 = ir.IntType(32), ir.IntType(64)
_TIMESPEC = ir.LiteralStructType([_I64, _I64])  # struct timespec on x86_64 and aarch64


def _timespec_of(builder: Any, ns: Any) -> Any:
    """A ``struct timespec`` on the stack holding ``ns`` nanoseconds (``ns >= 0``)."""
    ts = cgutils.alloca_once(builder, _TIMESPEC)
    billion = ir.Constant(_I64, NS_PER_S)
    builder.store(builder.sdiv(ns, billion), cgutils.gep_inbounds(builder, ts, 0, 0))
    builder.store(builder.srem(ns, billion), cgutils.gep_inbounds(builder, ts, 0, 1))
    return ts


def _clock_gettime_ns_typer(typingctx: Any) -> Any:
    sig = types.int64()

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        ts = cgutils.alloca_once(builder, _TIMESPEC)
        fnty = ir.FunctionType(_I32, [_I32, _TIMESPEC.as_pointer()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "clock_gettime")
        builder.call(fn, [ir.Constant(_I32, CLOCK_MONOTONIC), ts])
        sec = builder.load(cgutils.gep_inbounds(builder, ts, 0, 0))
        nsec = builder.load(cgutils.gep_inbounds(builder, ts, 0, 1))
        return builder.add(builder.mul(sec, ir.Constant(_I64, NS_PER_S)), nsec)

    return sig, codegen


_clock_gettime_ns: Any = intrinsic(_clock_gettime_ns_typer)


def _clock_nanosleep_abs_typer(typingctx: Any, ns: Any) -> Any:
    if not isinstance(ns, types.Integer):
        return None
    sig = types.int64(types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        ts = _timespec_of(builder, args[0])
        fnty = ir.FunctionType(_I32, [_I32, _I32, _TIMESPEC.as_pointer(),
                                      _TIMESPEC.as_pointer()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "clock_nanosleep")
        rc = builder.call(fn, [ir.Constant(_I32, CLOCK_MONOTONIC),
                               ir.Constant(_I32, TIMER_ABSTIME), ts,
                               ir.Constant(_TIMESPEC.as_pointer(), None)])
        return builder.sext(rc, _I64)

    return sig, codegen


_clock_nanosleep_abs: Any = intrinsic(_clock_nanosleep_abs_typer)


def _recv_dontwait_typer(typingctx: Any, fd: Any, buf: Any, n: Any) -> Any:
    if not (isinstance(buf, types.Array) and buf.dtype == types.uint8):
        return None
    sig = types.int64(types.int64, buf, types.int64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        fd_v, buf_v, n_v = args
        array = context.make_array(signature.args[1])(context, builder, buf_v)
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(_I64, [_I32, i8p, _I64, _I32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "recv")
        return builder.call(fn, [builder.trunc(fd_v, _I32), builder.bitcast(array.data, i8p),
                                 n_v, ir.Constant(_I32, MSG_DONTWAIT)])

    return sig, codegen


_recv_dontwait: Any = intrinsic(_recv_dontwait_typer)


@jit_inline
def monotonic_ns() -> int:
    """``CLOCK_MONOTONIC`` now [ns]."""
    return _clock_gettime_ns()


@jit_inline
def sleep_until_ns(t_ns: int) -> int:
    """Sleep until ``CLOCK_MONOTONIC`` reads ``t_ns`` (at once if it has passed): 0, or the
    error number (``EINTR``: a signal woke it early; the caller looks at the clock anyway)."""
    return _clock_nanosleep_abs(max(t_ns, 0))


@jit_inline
def wire_poll(fd: int, buf: Any) -> int:
    """``recv(fd, buf, len(buf), MSG_DONTWAIT)``: the queued frame's size, 0 (a
    connection-oriented peer closed its end), or -1 (nothing queued, or an error)."""
    return _recv_dontwait(fd, buf, buf.size)


@jit_inline
def wire_spin_read(fd: int, buf: Any, timeout_ns: int) -> int:
    """The next frame, polled for without blocking (:func:`wire_poll` in a loop) until one
    comes or ``timeout_ns`` have passed: its size, 0 (the peer closed or the socket was shut
    down), or -1 (the timeout). A busy-polling reader never sleeps, so no wake-up latency
    stands between a frame's arrival and its read; it keeps one CPU busy meanwhile."""
    n = wire_poll(fd, buf)
    if n >= 0:
        return n
    deadline = monotonic_ns() + timeout_ns
    while True:
        n = wire_poll(fd, buf)
        if n >= 0 or monotonic_ns() > deadline:
            return n
