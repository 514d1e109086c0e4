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
