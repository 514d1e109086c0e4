"""The SSP system: SSD/SSV sources against the SSP 1.0 XSD, the FMUs and MODEL.md; the packer."""

from __future__ import annotations

import hashlib
import zipfile
from pathlib import Path

import pytest
from lxml import etree

from bopcrane_ssp.pack import PARAMETER_SETS, SOURCE_DIR, SspPackError, pack_ssp, validate_ssp

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
AX = ["x", "y", "z", "psi", "theta", "phi"]
DECK_SIGNALS = [f"deck.{a}{s}" for a in AX for s in ("", "_dot", "_ddot")]
DRIVE_INPUTS = [f"drive.delta{k}{s}" for k in (1, 4) for s in ("", "_dot", "_ddot")]
# system outputs: every leg force, rope tension and elongation (Fig. 9), guide sums, drives, load on the deck
MAIN_OUTPUTS = (
    [f"P{k}.{c}" for k in range(1, 5) for c in ("Fx", "Fy", "Fz")]
    + ["rope1.F", "rope1.elongation", "rope2.F", "rope2.elongation", "guide.Fx_sum", "guide.Fy_sum",
       "drive.F1", "drive.F4"]
    + [f"deck_load.{c}" for c in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
)
# MODEL.md section 5, Table 1: (condition index, heading)
TABLE1 = {f"{c}_{h}": (i, float(h)) for i, c in enumerate(("operational", "survival")) for h in (0, 45, 90)}


def _schema(name: str) -> etree.XMLSchema:
    import fmpy.ssp

    return etree.XMLSchema(file=str(Path(fmpy.ssp.__file__).parent / "schema" / name))


@pytest.fixture(scope="module")
def ssd() -> etree._ElementTree:
    return etree.parse(str(SOURCE_DIR / "SystemStructure.ssd"))


@pytest.fixture(scope="module")
def ssp_file(tmp_path_factory, deck_fmu, crane_fmu) -> Path:
    return pack_ssp(tmp_path_factory.mktemp("ssp"), {"deck_motion": deck_fmu, "bopcrane": crane_fmu})


def _connectors(el) -> dict[str, tuple[str, str]]:
    out = {}
    for c in el.findall("ssd:Connectors/ssd:Connector", NS):
        (typ,) = list(c)
        out[c.get("name")] = (c.get("kind"), etree.QName(typ).localname)
    return out


def _component(ssd, name):
    (el,) = ssd.getroot().findall(f"ssd:System/ssd:Elements/ssd:Component[@name='{name}']", NS)
    return el


def test_sources_validate_against_ssp_xsd(ssd):
    schema = _schema("SystemStructureDescription.xsd")
    assert schema.validate(ssd), schema.error_log
    ssv_schema = _schema("SystemStructureParameterValues.xsd")
    for name in PARAMETER_SETS:
        tree = etree.parse(str(SOURCE_DIR / f"{name}.ssv"))
        assert ssv_schema.validate(tree), (name, ssv_schema.error_log)


def test_osp_fixed_step_annotation(ssd):
    # libcosim reads DefaultExperiment/Annotations/Annotation[type=com.opensimulationplatform]/osp:Algorithm/
    # osp:FixedStepAlgorithm/@baseStepSize (ssp_parser.cpp); without osp:Algorithm it throws
    (fsa,) = ssd.getroot().findall(
        "ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']"
        "/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    assert float(fsa.get("baseStepSize")) == 0.01


def test_components_connections_and_system_connectors(ssd):
    root = ssd.getroot()
    comps = root.findall("ssd:System/ssd:Elements/ssd:Component", NS)
    assert [(c.get("name"), c.get("source")) for c in comps] == [
        ("deck", "resources/deck_motion.fmu"), ("crane", "resources/bopcrane.fmu")]
    conns = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
             for c in root.findall("ssd:System/ssd:Connections/ssd:Connection", NS)]
    internal = [c for c in conns if c[0] and c[2]]
    assert internal == [("deck", n, "crane", n) for n in DECK_SIGNALS]
    assert [c for c in conns if c[0] is None] == [(None, n, "crane", n) for n in DRIVE_INPUTS]
    assert [c for c in conns if c[2] is None] == [("crane", n, None, n) for n in MAIN_OUTPUTS]
    system = _connectors(root.find("ssd:System", NS))
    assert system == {**{n: ("input", "Real") for n in DRIVE_INPUTS}, **{n: ("output", "Real") for n in MAIN_OUTPUTS}}


def test_every_connector_typed_with_a_defined_unit(ssd):
    root = ssd.getroot()
    units = {u.get("name") for u in root.findall("ssd:Units/ssc:Unit", NS)}
    for c in root.iter(f"{{{NS['ssd']}}}Connector"):
        kids = list(c)
        assert len(kids) == 1 and etree.QName(kids[0]).namespace == NS["ssc"], c.get("name")
        unit = kids[0].get("unit")
        assert unit is None or unit in units, (c.get("name"), unit)


def test_parameter_sets_bind_to_deck_with_table1_values(ssd):
    deck = _component(ssd, "deck")
    sources = [b.get("source") for b in deck.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)]
    assert sources == [f"resources/{n}.ssv" for n in PARAMETER_SETS]
    assert _component(ssd, "crane").find("ssd:ParameterBindings", NS) is None
    for name in PARAMETER_SETS:
        root = etree.parse(str(SOURCE_DIR / f"{name}.ssv")).getroot()
        assert root.get("name") == name
        params = {p.get("name"): list(p)[0] for p in root.findall("ssv:Parameters/ssv:Parameter", NS)}
        assert set(params) == {"sea.condition", "sea.heading"}
        assert etree.QName(params["sea.condition"]).localname == "Integer"
        assert etree.QName(params["sea.heading"]).localname == "Real"
        assert (int(params["sea.condition"].get("value")), float(params["sea.heading"].get("value"))) == TABLE1[name]


def test_connectors_match_the_fmus(ssp_file, ssd):
    """Every component connector is an FMU variable of the same causality and type (the FMUs are the truth)."""
    from fmpy import read_model_description

    for comp, fmu in (("deck", "deck_motion.fmu"), ("crane", "bopcrane.fmu")):
        with zipfile.ZipFile(ssp_file) as zf:
            tmp = ssp_file.parent / f"check_{fmu}"
            tmp.write_bytes(zf.read(f"resources/{fmu}"))
        md = read_model_description(str(tmp))
        variables = {v.name: (v.causality, v.type) for v in md.modelVariables}
        for name, (kind, typ) in _connectors(_component(ssd, comp)).items():
            assert name in variables, (comp, name)
            assert variables[name] == (kind, typ), (comp, name, variables[name], (kind, typ))
        if comp == "crane":  # all MODEL.md section 6 outputs are connectors
            outs = {n for n, (c, _) in variables.items() if c == "output"}
            assert outs == {n for n, (k, _) in _connectors(_component(ssd, comp)).items() if k == "output"}


def test_pack_layout_and_fmpy_validation(ssp_file):
    with zipfile.ZipFile(ssp_file) as zf:
        names = zf.namelist()
        infos = zf.infolist()
    assert names == ["SystemStructure.ssd", "resources/bopcrane.fmu", "resources/deck_motion.fmu"] + [
        f"resources/{n}.ssv" for n in PARAMETER_SETS]
    assert {i.date_time for i in infos} == {(1980, 1, 1, 0, 0, 0)}
    validate_ssp(ssp_file)  # fmpy.ssp.ssd.read_ssd(validate=True): SSD and the bound SSVs
    from fmpy.ssp.ssd import read_ssd

    sets = [ps.name for b in read_ssd(str(ssp_file)).system.elements[0].parameterBindings for ps in b.parameterValues]
    assert sets == list(PARAMETER_SETS)


def test_pack_is_deterministic(tmp_path, deck_fmu, crane_fmu):
    fmus = {"deck_motion": deck_fmu, "bopcrane": crane_fmu}
    a = pack_ssp(tmp_path / "a", fmus)
    b = pack_ssp(tmp_path / "b", fmus)
    assert hashlib.sha256(a.read_bytes()).digest() == hashlib.sha256(b.read_bytes()).digest()
    assert not list((tmp_path / "a").glob(".*tmp"))  # no temp file left behind


def test_pack_rejects_bad_inputs(tmp_path, deck_fmu):
    with pytest.raises(SspPackError, match=r"missing \['bopcrane'\]"):
        pack_ssp(tmp_path, {"deck_motion": deck_fmu})
    with pytest.raises(SspPackError, match=r"unknown \['extra'\]"):
        pack_ssp(tmp_path, {"deck_motion": deck_fmu, "bopcrane": deck_fmu, "extra": deck_fmu})
    with pytest.raises(SspPackError, match="no such file"):
        pack_ssp(tmp_path, {"deck_motion": deck_fmu, "bopcrane": tmp_path / "nope.fmu"})
    assert not (tmp_path / "BOPCrane.ssp").exists()
