"""The FMU build fix-ups: units, model structure, descriptions, GUID."""

import math
import zipfile

import pytest
from fmpy import read_model_description

from bopcrane_fmu.build import BuildError, fix_model_description, main, unit_exponents

RAW = b"""<?xml version="1.0" ?>
<fmiModelDescription fmiVersion="2.0" modelName="X" guid="{abc}" generationDateAndTime="2024-01-01T00:00:00+00:00">
  <CoSimulation modelIdentifier="X"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" description="an input" causality="input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" description="an output" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="p" valueReference="2" description="a parameter" causality="parameter" variability="fixed"><Integer start="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>
"""


@pytest.mark.parametrize(
    "unit, exps, factor",
    [
        ("N.s/m", {"kg": 1, "s": -1}, 1.0),
        ("kg.m2", {"kg": 1, "m": 2}, 1.0),
        ("N.m", {"kg": 1, "m": 2, "s": -2}, 1.0),
        ("rad/s2", {"rad": 1, "s": -2}, 1.0),
        ("deg", {"rad": 1}, math.pi / 180),
        ("1", {}, 1.0),
    ],
)
def test_unit_exponents(unit, exps, factor):
    assert unit_exponents(unit) == (exps, factor)


def test_unknown_unit_symbol_is_an_error():
    with pytest.raises(BuildError, match="'furlong'"):
        unit_exponents("furlong/s")


def test_fix_adds_units_structure_and_drops_the_date():
    fixed = fix_model_description(RAW, model_name="m", units={"u": "m/s", "y": "N"}, guid="{g}")
    text = fixed.decode()
    assert "generationDateAndTime" not in text and 'guid="{g}"' in text
    assert '<Unit name="N">' in text and 'unit="m/s"' in text
    assert text.index("<UnitDefinitions>") < text.index("<ModelVariables>")
    assert '<Outputs>\n      <Unknown index="2" />' in text
    assert '<InitialUnknowns>\n      <Unknown index="2" />' in text
    assert 'modelIdentifier="m"' in text and 'modelName="m"' in text


def test_fix_refuses_missing_descriptions_and_bad_units():
    with pytest.raises(BuildError, match=r"without description: \['y'\]"):
        fix_model_description(RAW.replace(b' description="an output"', b""), model_name="m", units={})
    with pytest.raises(BuildError, match="not Real"):
        fix_model_description(RAW, model_name="m", units={"p": "1"})
    with pytest.raises(BuildError, match="do not exist"):
        fix_model_description(RAW, model_name="m", units={"nope": "m"})


def test_build_all_command_validates_both(tmp_path, capsys, crane_fmu):
    # crane_fmu: skip while the core is not there
    assert main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "deck_motion.fmu: 0 problem(s)" in out and "bopcrane.fmu: 0 problem(s)" in out
    # identical sources: byte-identical to the session build
    assert (tmp_path / "bopcrane.fmu").read_bytes() == crane_fmu.read_bytes()
    md = read_model_description(str(tmp_path / "bopcrane.fmu"))
    names = zipfile.ZipFile(tmp_path / "bopcrane.fmu").namelist()
    assert "binaries/linux64/bopcrane.so" in names and "resources/bopcrane/default_params.toml" in names
    assert md.guid.startswith("{") and len(md.guid) == 38


# ------------------------------------------------------------- status shim


FMI2_FUNCTIONS = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
    "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus",
}


def _dynamic_symbols(data: bytes, tmp_path) -> set:
    import shutil
    import subprocess

    if shutil.which("nm") is None:
        pytest.skip("nm (binutils) not installed")
    lib = tmp_path / "lib.so"
    lib.write_bytes(data)
    out = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True)
    return {line.split()[-1] for line in out.stdout.splitlines() if line.strip()}


def test_binaries_are_the_shim_and_pythonfmus_own(crane_fmu, tmp_path):
    from pathlib import Path

    import pythonfmu

    from bopcrane_fmu.build import SHIM_TARGET, compile_shim

    theirs = Path(pythonfmu.__file__).parent / "resources" / "binaries"
    with zipfile.ZipFile(crane_fmu) as z:
        names = set(z.namelist())
        assert {n for n in names if n.startswith("binaries/")} == {
            "binaries/linux64/bopcrane.so", f"binaries/linux64/{SHIM_TARGET}", "binaries/win64/bopcrane.dll"}
        assert z.read("binaries/linux64/bopcrane.so") == compile_shim()
        assert z.read(f"binaries/linux64/{SHIM_TARGET}") == (theirs / "linux64" / "libpythonfmu-export.so").read_bytes()
        assert z.read("binaries/win64/bopcrane.dll") == (theirs / "win64" / "pythonfmu-export.dll").read_bytes()
        # the shim exports the FMI 2.0 functions PythonFMU exports, and nothing else
        assert _dynamic_symbols(z.read("binaries/linux64/bopcrane.so"), tmp_path) == FMI2_FUNCTIONS
        assert FMI2_FUNCTIONS <= _dynamic_symbols(z.read(f"binaries/linux64/{SHIM_TARGET}"), tmp_path)


def test_shim_compile_is_deterministic_and_cached(tmp_path, monkeypatch):
    from bopcrane_fmu.build import compile_shim

    monkeypatch.setenv("BOPCRANE_CACHE", str(tmp_path / "a"))
    first = compile_shim()
    cached = list((tmp_path / "a" / "fmi2_shim").glob("*.so"))
    assert len(cached) == 1 and cached[0].read_bytes() == first
    monkeypatch.setenv("BOPCRANE_CACHE", str(tmp_path / "b"))
    assert compile_shim() == first  # a fresh compile gives the same bytes: the GUID stays deterministic


def test_no_compiler_is_a_clear_build_error(tmp_path, monkeypatch):
    from bopcrane_fmu.build import DECK_SLAVE, PROJECT_ROOT, build_fmu

    monkeypatch.setenv("BOPCRANE_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(BuildError, match="no C compiler found") as e:
        build_fmu(DECK_SLAVE, tmp_path, model_name="deck_motion", project_files=[PROJECT_ROOT / "deck_motion"])
    assert "status_shim=False" in str(e.value)
    monkeypatch.setenv("CC", "no-such-cc")
    with pytest.raises(BuildError, match="'no-such-cc' not found"):
        build_fmu(DECK_SLAVE, tmp_path, model_name="deck_motion", project_files=[PROJECT_ROOT / "deck_motion"])


def test_compiled_kernel_of_this_interpreter_is_bundled(crane_fmu):
    import importlib.machinery

    from bopcrane_fmu.build import PROJECT_ROOT, _is_extension_module

    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    assert _is_extension_module(f"_kernel{suffix}") and _is_extension_module("_kernel.abi3.so")
    assert not _is_extension_module("_kernel.cpython-39-x86_64-linux-gnu.so")  # another interpreter's
    assert not _is_extension_module("_kernel.c") and not _is_extension_module("results.so.bak")
    built = sorted(p.name for p in (PROJECT_ROOT / "bopcrane").iterdir() if _is_extension_module(p.name))
    names = zipfile.ZipFile(crane_fmu).namelist()
    top = [n.rpartition("/")[2] for n in names if n.startswith("resources/bopcrane/") and n.count("/") == 2]
    assert sorted(n for n in top if _is_extension_module(n)) == built
    assert "resources/bopcrane/_kernel.c" not in names
