"""The one place that decides how step functions are compiled.

Every per-sample function of the simulator and the firmware is written once, in plain
Python on numbers and numpy arrays, and decorated with :func:`jit`. With numba's standard
switch ``NUMBA_DISABLE_JIT=1`` in the environment the very same source runs as pure
CPython; the test-suite runs both paths and compares them.

Compiled code is cached on disk, in a folder named after a hash of the sources it can depend
on (``$XDG_CACHE_HOME/porpoise/numba/<hash>``, or ``NUMBA_CACHE_DIR`` when the user sets
it): every module that uses :func:`jit` and, transitively, every project module these
import. numba's own cache checks only the timestamp of the file of each cached function,
so a change in a function it inlined from another module (the firmware step inside the
co-simulation loop), or in a constant it froze, would otherwise run stale machine code.
Modules outside that closure (the command line, the fault suite, reports) can change
without a recompile.
"""

from __future__ import annotations

import ast
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])

_PACKAGES = ("plant_sim", "firmware_model", "hil")


def _project_imports(path: Path, root: Path) -> set[Path]:
    """The project modules ``path`` imports (``from pkg.mod import ...``, ``import pkg.mod``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_bytes())):
        names = ([node.module or ""] if isinstance(node, ast.ImportFrom)
                 else [a.name for a in node.names] if isinstance(node, ast.Import) else [])
        for name in names:
            parts = name.split(".")
            if parts[0] in _PACKAGES:
                mod = root.joinpath(*parts)
                found |= {p for p in (mod.with_suffix(".py"), mod / "__init__.py") if p.exists()}
    return found


def compiled_sources(root: Path) -> list[Path]:
    """Modules that use :func:`jit`, and every project module they import, transitively."""
    todo = [p for pkg in _PACKAGES for p in sorted((root / pkg).rglob("*.py"))
            if b"\n@jit" in p.read_bytes()]
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path not in seen:
            seen.add(path)
            todo.extend(_project_imports(path, root) - seen)
    return sorted(seen)


def _source_digest() -> str:
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in compiled_sources(root):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cache_root() -> Path:
    """The project's folder in the user's cache (``$XDG_CACHE_HOME/porpoise``)."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "porpoise"


def cache_dir() -> str:
    """The cache folder of this source tree (the VM runs use a sibling ``-vm`` folder)."""
    return str(cache_root() / "numba" / _source_digest())


if not os.environ.get("NUMBA_CACHE_DIR"):
    numba.config.CACHE_DIR = cache_dir()  # type: ignore[attr-defined]


def _check_cache_folders_once() -> None:
    """numba checks that a function's cache folder is writable by creating and deleting a
    file in it, for every cached function as it is decorated
    (``_CacheLocator.ensure_cache_path``). In the VM, on its 9p mount, that was 22 ms a
    function (0.4 ms on the host), 3 s of the guest runner's start for the 133 functions
    the nodes import (docs/hil.md, "Start-up"). Here each folder is checked once in a
    process: the first function's check, numba's own, stands for the others of its folder;
    a check that fails is repeated, as numba would."""
    from numba.core.caching import _CacheLocator

    check = _CacheLocator.ensure_cache_path
    if getattr(check, "once", False):
        return
    writable: set[str] = set()

    def ensure_cache_path(self: Any) -> None:
        path = self.get_cache_path()
        if path not in writable:
            check(self)
            writable.add(path)

    ensure_cache_path.once = True  # type: ignore[attr-defined]
    _CacheLocator.ensure_cache_path = ensure_cache_path  # type: ignore[method-assign]


_check_cache_folders_once()


def jit_inline(func: F) -> F:
    """As :func:`jit`, and inlined into compiled callers at numba's IR level (the per-sample
    plant functions, so the loop keeps its state in registers)."""
    return cast("F", numba.njit(cache=True, nogil=True, inline="always")(func))


def entry_point(func: F, *args: Any) -> F:
    """The compiled code of ``func`` for the numba types of ``args``, without the dispatch.

    A call through numba's dispatcher first computes the numba type of every argument, and
    for the NamedTuples of constants and state that is most of the cost of a per-sample
    call (about 3 us of 3.5 us on the host, measured for ``plant_advance`` and ``fw_mode``).
    The node loops, which call the same function with the same state objects every cycle,
    resolve it once with this function and call the result.

    Parameters
    ----------
    func : callable
        A function decorated with :func:`jit` or :func:`jit_inline`.
    *args
        Arguments of the types every later call will pass: the very state and constant
        objects, and scalars of the kinds to come (``float`` for float, ``int`` for int).

    Returns
    -------
    callable
        The entry point (compiled, or loaded from the cache, now), or ``func`` itself when
        ``NUMBA_DISABLE_JIT=1``. It converts scalars as numba does, but it does not check
        array dtypes: an array of another dtype would be reinterpreted, not refused, so
        arrays and NamedTuples passed later must be the ones given here.
    """
    if not isinstance(func, numba.core.dispatcher.Dispatcher):
        return func
    signature = tuple(func.typeof_pyval(a) for a in args)
    return cast("F", func.compile(signature))


def jit_borrowed(func: F) -> F:
    """As :func:`jit`, compiled without numba's reference counting: for the per-sample loops
    whose every array belongs to (and is kept alive by) their caller.

    At every call of a :func:`jit_inline` function numba counts a reference to every array
    of the NamedTuples it is given, and its pruning pass leaves the pairs it cannot match
    within one basic block (numba issues 2345 and 2350; the step's branches split them):
    two atomic operations per array and per call. In the firmware step's compiled loop they
    were nine tenths of its time (0.28 us a sample with them, 0.025 us without, the same
    loop side by side), and they grow with the arrays a step is handed (the laser step's:
    ``docs/laser.md``, "Speed"). The arithmetic is the same, bit for bit.

    A function compiled so cannot allocate (numba refuses to compile one that creates an
    array: it needs the runtime); it may take arrays, NamedTuples of arrays, and call
    :func:`jit` and :func:`jit_inline` functions. ``_nrt`` is numba's own switch, an
    option its dispatcher takes and its maintainers use (the issues above); the suite's
    bit-exact tests run the loops compiled with it. numba's cache does not key its entries
    on it: a function changed from one decorator to the other is safe here only because
    the cache folder is named after the sources (:func:`cache_dir`).
    """
    options: dict[str, Any] = {"cache": True, "nogil": True, "_nrt": False}  # not in stubs
    return cast("F", numba.njit(**options)(func))


def jit(func: F) -> F:
    """Compile ``func`` with numba in nopython mode, cached on disk.

    Parameters
    ----------
    func : callable
        A function using only numba-supported Python and numpy.

    Returns
    -------
    callable
        The numba dispatcher (or ``func`` itself when ``NUMBA_DISABLE_JIT=1``).
    """
    return cast("F", numba.njit(cache=True, nogil=True)(func))


def light_cache_loads() -> None:
    """Load compiled code from the cache without numba's full target refresh (this process).

    numba refreshes its CPU target before every cache load (``FunctionCache.load_overload``:
    ``target_context.refresh()``): the first time, that imports every lowering
    implementation it has (``numba.np.arraymath``, ``arrayobj``, ``linalg``, the typed
    containers, ...) and installs their registries, which only a compilation uses. Machine
    code loaded from the cache needs none of the registries; it needs numba's runtime (``NRT_*``
    symbols, :func:`numba.core.runtime.rtsys.initialize`), which this keeps, and the modules
    its code's environments live in, which numba's load imports itself. In the
    emulated VM the full refresh took 7.6-9 s of a node's start, the runtime 1.5-2 s
    (docs/hil.md, "Start-up").

    Only the cache load is changed: a miss still compiles, and numba's compiler then runs
    the full refresh itself (``CompilerBase.__init__``). Idempotent; the HIL node processes
    call it before they load their code.
    """
    from numba.core.caching import FunctionCache
    from numba.core.runtime import rtsys

    full_load = FunctionCache.load_overload
    if getattr(full_load, "light", False):
        return

    def load_overload(self: Any, sig: Any, target_context: Any) -> Any:
        target_context.refresh = lambda: rtsys.initialize(target_context)
        try:
            return full_load(self, sig, target_context)
        finally:
            del target_context.refresh  # the class's own again, for any compilation

    load_overload.light = True  # type: ignore[attr-defined]
    FunctionCache.load_overload = load_overload  # type: ignore[method-assign]
