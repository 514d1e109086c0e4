"""Process exit with the status shim (fmu/fmi2_shim.c, "Exit order").

PythonFMU 0.7's library resets its ``std::shared_ptr<PyState>`` in an
``__attribute__((destructor))``; at process exit that runs after exit() has run
the shared_ptr's own (``__cxa_atexit``) destructor, a write into a freed heap
block per resident copy of the library, which aborted whole test runs now and
then ("corrupted double-linked list", exit 134). The shim calls the library's
``finalizePythonInterpreter`` from an atexit handler registered after the
library's load, so the reset comes first. The heap damage itself is not
reproducible on demand, so these tests check the order with a stand-in
library that has PythonFMU's structure and exits with status 99 when the reset
comes after its static destructor.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the status shim is linux64 only")

#: PythonFMU's structure: a static destructor registered at load (atexit from a shared
#: library is __cxa_atexit with its DSO handle, as for C++ statics), a destructor function
#: resetting the same object, the exported reset, and every fmi2 function the shim loads.
FAKE_PYTHONFMU = r"""
#include <stdlib.h>
#include <unistd.h>

static int destroyed, reset;
static void static_destructor(void) { destroyed = 1; }          /* ~shared_ptr<PyState> */
__attribute__((constructor)) static void on_load(void) { atexit(static_destructor); }

void finalizePythonInterpreter(void)                               /* pyState = nullptr */
{
    static const char msg[] = "fake pythonfmu: reset after the static destructor\n";
    if (destroyed && !reset) {
        ssize_t ignored = write(2, msg, sizeof msg - 1);
        (void)ignored;
        _exit(99);
    }
    reset = 1;
}
__attribute__((destructor)) static void on_unload(void) { finalizePythonInterpreter(); }

static int component;
void *fmi2Instantiate(const char *n, int t, const char *g, const char *r, const void *f, int v, int l)
{
    (void)n; (void)t; (void)g; (void)r; (void)f; (void)v; (void)l;
    return &component;
}
void fmi2FreeInstance(void *c) { (void)c; }
#define STUB(name) int fmi2##name(void) { return 0; }
STUB(GetTypesPlatform) STUB(GetVersion) STUB(SetDebugLogging) STUB(SetupExperiment)
STUB(EnterInitializationMode) STUB(ExitInitializationMode) STUB(Terminate) STUB(Reset)
STUB(GetReal) STUB(GetInteger) STUB(GetBoolean) STUB(GetString) STUB(SetReal) STUB(SetInteger)
STUB(SetBoolean) STUB(SetString) STUB(GetFMUstate) STUB(SetFMUstate) STUB(FreeFMUstate)
STUB(SerializedFMUstateSize) STUB(SerializeFMUstate) STUB(DeSerializeFMUstate)
STUB(GetDirectionalDerivative) STUB(SetRealInputDerivatives) STUB(GetRealOutputDerivatives)
STUB(DoStep) STUB(CancelStep) STUB(GetStatus) STUB(GetRealStatus) STUB(GetIntegerStatus)
STUB(GetBooleanStatus) STUB(GetStringStatus)
"""

#: A host as FMPy is one: for each shim (one per extracted FMU) load it, instantiate, free,
#: dlclose (FMPy's freeLibrary); then exit normally.
HOST = textwrap.dedent(r"""
    import _ctypes, ctypes, os, sys
    n = int(sys.argv[1])
    callbacks = (ctypes.c_void_p * 5)()  # no logger, no memory functions: not used here
    for path in sys.argv[2:]:
        shim = ctypes.CDLL(path)
        shim.fmi2Instantiate.restype = ctypes.c_void_p
        shim.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                                         ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
        shim.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
        for i in range(n):
            c = shim.fmi2Instantiate(b"x%d" % i, 1, b"{}", b"file:///", ctypes.addressof(callbacks), 0, 0)
            assert c, "fmi2Instantiate returned NULL"
            shim.fmi2FreeInstance(c)
        _ctypes.dlclose(shim._handle)
        try:
            ctypes.CDLL(path, mode=os.RTLD_NOLOAD)
            print("resident")
        except OSError:
            print("unloaded")
""")


def _run_host(tmp_path, instances, shims):
    return subprocess.run([sys.executable, "-c", HOST, str(instances)] + [str(s) for s in shims], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)


def _cc():
    for name in (os.environ.get("CC", "").strip() or None, "cc", "gcc", "clang"):
        if name and shutil.which(name.split()[0]):
            return name.split()
    pytest.skip("no C compiler")


def _shim_with_fake_pythonfmu(folder: Path) -> Path:
    from bopcrane_fmu.build import SHIM_TARGET, compile_shim

    folder.mkdir()
    (folder / "fake.c").write_text(FAKE_PYTHONFMU)
    subprocess.run(_cc() + ["-shared", "-fPIC", "-O2", "-o", SHIM_TARGET, "fake.c"], cwd=folder, check=True,
                   capture_output=True, text=True)
    shim = folder / "model.so"
    shim.write_bytes(compile_shim())
    return shim


@pytest.mark.parametrize("instances", [1, 3])
def test_pythonfmu_reset_comes_before_its_static_destructor_at_exit(tmp_path, instances):
    shim = _shim_with_fake_pythonfmu(tmp_path / "lib")
    run = _run_host(tmp_path, instances, [shim])
    assert run.returncode == 0, f"exit status {run.returncode}: {run.stderr[-2000:]}"
    # pinned: the atexit handler and the logger PythonFMU's instances hold stay mapped
    assert run.stdout.split() == ["resident"]


def test_each_copy_gets_its_reset(tmp_path):
    """One copy of the library per extracted FMU: each shim copy resets its own."""
    shims = [_shim_with_fake_pythonfmu(tmp_path / f"lib{i}") for i in range(3)]
    run = _run_host(tmp_path, 2, shims)
    assert run.returncode == 0, f"exit status {run.returncode}: {run.stderr[-2000:]}"
    assert run.stdout.split() == ["resident"] * 3


def test_pythonfmu_still_exports_the_reset():
    """The shim relies on PythonFMU's exported finalizePythonInterpreter; a PythonFMU without
    it needs the exit order looked at again (the shim then silently does nothing)."""
    import pythonfmu

    lib = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
    out = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True)
    assert "finalizePythonInterpreter" in {line.split()[-1] for line in out.stdout.splitlines() if line.strip()}
