"""The VM route run: a command inside one throwaway VM boot with vcan0 up.

Whether the VM is needed, and what it lacks, is decided by the door (:mod:`hil.vcan.door`);
here the command is only run: :func:`run_where_vcan` (a command where vcan0 is up, on the
host or in one VM boot), :func:`run_in_vm` (any command in the VM), :func:`rerun_in_vm` (a
``porpoise`` command again, ``--vm never``).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable, Mapping, Sequence
from importlib.resources import as_file
from pathlib import Path

from hil.vcan.door import EXIT_TIMEOUT, Door, VmPolicy, ensure_vm_tools, open_door, vm_script
from hil.vcan.vm_probe import VmProbe


def numba_vm_cache() -> Path:
    """The guest's numba cache folder (its emulated CPU differs: its own compiled code)."""
    from plant_sim.jit import cache_dir

    path = Path(cache_dir() + "-vm")
    path.mkdir(parents=True, exist_ok=True)
    return path


def guest_pyc_dir() -> Path:
    """The guest's byte-code folder (``PYTHONPYCACHEPREFIX``, :mod:`hil.vcan.warm`): one for
    every source tree, its files checked against their sources' times as Python does."""
    from plant_sim.jit import cache_root

    path = cache_root() / "pyc-vm"
    path.mkdir(parents=True, exist_ok=True)
    return path


def vm_command(script: Path, command: Sequence[str], *, vm: VmProbe, rwdirs: Sequence[Path],
               env: Mapping[str, str], timeout_s: float, cwd: Path) -> list[str]:
    """The argv that boots the VM (``vm``'s kernel and cache) and runs ``command`` there
    (in ``cwd``)."""
    cmd = ["bash", str(script), "--cache", str(vm.cache), "--kernel", str(vm.kernel),
           "--cwd", str(cwd)]
    for d in rwdirs:
        cmd += ["--rwdir", str(d)]
    for name, value in env.items():
        cmd += ["--env", f"{name}={value}"]
    return [*cmd, "--timeout", str(int(timeout_s)), "--", *command]


def run_in_vm(command: Sequence[str], *, rwdirs: Sequence[Path], env: Mapping[str, str],
              timeout_s: float, cwd: Path | None = None, capture: bool = False
              ) -> subprocess.CompletedProcess[str]:
    """Boot one VM with vcan0 up and run ``command`` in it; its exit code is the result's.

    The numba cache of the guest is added to ``rwdirs`` and ``env`` here, filled first on
    the host for numba's portable CPU target (:mod:`hil.vcan.warm`).
    """
    from hil.vcan.warm import portable_env, warm_vm_cache

    vm = ensure_vm_tools(progress=_say)
    numba, pyc = numba_vm_cache(), guest_pyc_dir()
    warm_vm_cache(numba, pyc=pyc)
    with as_file(vm_script()) as script:
        argv = vm_command(script, command, vm=vm, rwdirs=[*rwdirs, numba],
                          env={**portable_env(numba, pyc=pyc), **env}, timeout_s=timeout_s,
                          cwd=(cwd or Path.cwd()).resolve())
        return subprocess.run(argv, check=False, text=True, capture_output=capture)


def _say(message: str) -> None:
    """A progress line on stderr (installing the VM's pieces, if any are missing)."""
    sys.stderr.write(f"porpoise: {message}\n")


def run_where_vcan(command: Sequence[str], *, channel: str, policy: VmPolicy,
                   rwdirs: Sequence[Path], env: Mapping[str, str], timeout_s: float,
                   progress: Callable[[str], None], cwd: Path | None = None,
                   capture: bool = False) -> tuple[Door, subprocess.CompletedProcess[str]]:
    """``command`` where ``channel`` is up: on the host, or inside one VM boot."""
    door = open_door(channel, policy=policy, progress=progress)
    if door.on_host:
        return door, run_on_host(command, env=env, timeout_s=timeout_s, cwd=cwd,
                                 capture=capture)
    return door, run_in_vm(command, rwdirs=rwdirs, env=env, timeout_s=timeout_s, cwd=cwd,
                           capture=capture)


def run_on_host(command: Sequence[str], *, env: Mapping[str, str], timeout_s: float,
                 cwd: Path | None, capture: bool) -> subprocess.CompletedProcess[str]:
    """``command`` here, under the same timeout rule as the VM script (exit 124)."""
    try:
        return subprocess.run(list(command), check=False, text=True, capture_output=capture,
                              cwd=cwd, env={**os.environ, **env}, timeout=timeout_s)
    except subprocess.TimeoutExpired as exc:
        return subprocess.CompletedProcess(list(command), EXIT_TIMEOUT,
                                           stdout=_text(exc.stdout), stderr=_text(exc.stderr))


def _text(raw: str | bytes | None) -> str:
    return raw.decode(errors="replace") if isinstance(raw, bytes) else (raw or "")


def rerun_in_vm(argv: Sequence[str], *, out: Path | None, timeout_s: float,
                progress: Callable[[str], None], what: str) -> int:
    """``porpoise ARGV --vm never [--out OUT]`` inside the VM; its exit code.

    Parameters
    ----------
    argv
        The subcommand and its options, as given (``--vm never`` and ``--out`` are appended;
        argparse takes the last of a repeated option).
    out
        The output folder (made absolute and writable in the guest), if the command has
        one.
    what
        What runs there, for the progress line.
    """
    progress(f"running {what} inside the VM (Python runs about 16x slower there: expect "
             "minutes)")
    command = [sys.executable, "-m", "hil", *argv, "--vm", VmPolicy.NEVER.value]
    if out is None:
        return run_in_vm(command, rwdirs=[], env={}, timeout_s=timeout_s).returncode
    out = out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    return run_in_vm([*command, "--out", str(out)], rwdirs=[out],
                     env={"MPLCONFIGDIR": f"{out}/.mpl"}, timeout_s=timeout_s).returncode
