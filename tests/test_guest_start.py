"""What the VM's guest is spared at its start: numba's lowering registries on cache loads
(:func:`plant_sim.jit.light_cache_loads`) and compiling the sources' byte code
(:mod:`hil.vcan.warm`'s byte-code folder)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from hil.run.node_fork import PRELOADS
from hil.vcan.warm import GUEST_ONLY_MODULES, PYC_PREFIX_ENV, warm_env

KERNEL = '''
import numba
import numpy as np


@numba.njit(cache=True)
def kernel(n):
    a = np.arange(n) * 0.5  # allocates: numba's runtime
    return np.sum(a), a.max()
'''


def _python(code: str, *, env: dict[str, str], cwd: Path) -> dict[str, object]:
    """``code`` run by a fresh interpreter; the JSON it printed last."""
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env, cwd=cwd,
                       capture_output=True, text=True, check=False, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_a_cache_load_skips_the_lowering_registries_and_a_compile_still_has_them(tmp_path):
    """A load still imports the modules its code's environments live in (``np.sum``'s is
    ``numba.np.arraymath``): only the registries no loaded code refers to stay out."""
    (tmp_path / "light_kernel.py").write_text(KERNEL)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(tmp_path)}
    full = _python("""
        import json
        from light_kernel import kernel
        print(json.dumps(kernel(11)))
    """, env=env, cwd=tmp_path)
    light = _python("""
        import json, sys
        import numba
        import numpy as np
        from plant_sim.jit import light_cache_loads
        MARKER = "numba.np.polynomial.polynomial_functions"  # a registry no load needs
        light_cache_loads()
        light_cache_loads()  # once is enough, twice changes nothing
        from light_kernel import kernel
        got = kernel(11)
        hits = sum(kernel.stats.cache_hits.values())
        registries = MARKER in sys.modules

        @numba.njit
        def fresh(a):
            return np.sum(a * a)

        print(json.dumps({"got": got, "hits": hits, "registries_on_load": registries,
                          "fresh": fresh(np.arange(4.0)),
                          "registries_after_compile": MARKER in sys.modules}))
    """, env=env, cwd=tmp_path)
    assert light == {"got": full, "hits": 1, "registries_on_load": False, "fresh": 14.0,
                     "registries_after_compile": True}


def test_the_warm_up_leaves_the_guest_no_module_to_compile(tmp_path):
    """After :func:`hil.vcan.warm.write_byte_code`, every process of the guest imports its
    modules from the byte-code folder: none compiled from source."""
    pyc = tmp_path / "pyc"
    warm = warm_env(tmp_path / "numba", pyc=pyc)
    assert "PYTHONDONTWRITEBYTECODE" not in warm and warm[PYC_PREFIX_ENV] == str(pyc)
    subprocess.run([sys.executable, "-c", "from hil.vcan.warm import write_byte_code; "
                    "write_byte_code()"], env=warm, check=True, timeout=300,
                   stdout=subprocess.DEVNULL)
    guest = {**warm, "PYTHONDONTWRITEBYTECODE": "1"}
    modules = sorted({*GUEST_ONLY_MODULES, *(m for ms in PRELOADS.values() for m in ms)})
    got = _python(f"""
        import importlib, json
        from importlib.machinery import SourceFileLoader
        compiled = []
        to_code = SourceFileLoader.source_to_code
        def counted(self, data, path, **kw):
            compiled.append(str(path))
            return to_code(self, data, path, **kw)
        SourceFileLoader.source_to_code = counted
        for name in {modules!r}:
            importlib.import_module(name)
        print(json.dumps(compiled))
    """, env=guest, cwd=Path.cwd())
    assert got == []
    assert any(pyc.rglob("hil/run/hil_run*.pyc")) and any(pyc.rglob("numba/__init__*.pyc"))


def test_each_cache_folder_is_checked_for_writing_once_a_process(tmp_path):
    """numba's writability check (a file created and deleted) once per folder, not once
    per cached function; the functions still cache (a second process loads them)."""
    (tmp_path / "many_kernels.py").write_text("import numba\n" + "".join(
        f"\n@numba.njit(cache=True)\ndef f{i}(x):\n    return x + {i}\n" for i in range(5)))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(tmp_path)}
    code = """
        import json, tempfile
        made = []
        temporary = tempfile.TemporaryFile
        def counted(*a, **kw):
            made.append(kw.get("dir"))
            return temporary(*a, **kw)
        tempfile.TemporaryFile = counted
        import plant_sim.jit
        import many_kernels as m
        values = [getattr(m, f"f{i}")(10) for i in range(5)]
        hits = sum(sum(getattr(m, f"f{i}").stats.cache_hits.values()) for i in range(5))
        print(json.dumps({"checks": len(made), "values": values, "hits": hits}))
    """
    first, second = (_python(code, env=env, cwd=tmp_path) for _ in range(2))
    assert first == {"checks": 1, "values": [10, 11, 12, 13, 14], "hits": 0}
    assert second == {"checks": 1, "values": [10, 11, 12, 13, 14], "hits": 5}
