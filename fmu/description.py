"""modelDescription.xml for FMI 2.0 and 3.0 co-simulation, from the controller's variables.

Written with ElementTree in a fixed order and without a generation date, so the same folder
gives the same bytes.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from .variables import Variable

# SI base-unit exponents of the units the controller's variables carry (FMI's BaseUnit), so an
# importer can check connections; a unit not listed is declared by name only.
_BASE = {"rad": {"rad": 1}, "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
         "rad/s3": {"rad": 1, "s": -3}, "rad/s^3": {"rad": 1, "s": -3}, "m": {"m": 1},
         "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2}, "m/s3": {"m": 1, "s": -3},
         "N.m": {"kg": 1, "m": 2, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2},
         "s": {"s": 1}, "Hz": {"s": -1}, "1/s": {"s": -1},
         "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1}, "N.s/m": {"kg": 1, "s": -1}}

CATEGORIES = (("logStatusWarning", "refused samples (the torque held)"),
              ("logStatusError", "refused calls: init, set_gains, a step that cannot run"))


def _number(x: float | int | bool) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    return repr(int(x)) if isinstance(x, int) else repr(float(x))


def _limits(v: Variable) -> dict[str, str]:
    cast = int if v.kind == "Integer" else float
    return {k: _number(cast(x)) for k, x in (("min", v.min), ("max", v.max)) if x is not None}


def _units(parent: ET.Element, variables: list[Variable]) -> None:
    units = sorted({v.unit for v in variables if v.unit})
    if not units:
        return
    defs = ET.SubElement(parent, "UnitDefinitions")
    for name in units:
        unit = ET.SubElement(defs, "Unit", name=name)
        if name in _BASE:
            ET.SubElement(unit, "BaseUnit", {k: str(v) for k, v in _BASE[name].items()})


def _head(version: str, identifier: str, token: str, description: str, tool: str) -> ET.Element:
    attrs = {"fmiVersion": version, "modelName": identifier, "description": description,
             "generationTool": tool, "variableNamingConvention": "structured"}
    attrs |= {"guid": token} if version == "2.0" else {"instantiationToken": token}
    if version == "2.0":
        attrs["numberOfEventIndicators"] = "0"
    return ET.Element("fmiModelDescription", attrs)


def _text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") \
        + "\n"


def _common(root: ET.Element, variables: list[Variable], step: float) -> ET.Element:
    """What both versions write after the co-simulation element: units, log categories, the
    default experiment; the (empty) ModelVariables element is returned."""
    _units(root, variables)
    logs = ET.SubElement(root, "LogCategories")
    for name, doc in CATEGORIES:
        ET.SubElement(logs, "Category", name=name, description=doc)
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stepSize=repr(step))
    return ET.SubElement(root, "ModelVariables")


def _attributes(v: Variable) -> tuple[dict[str, str], dict[str, str]]:
    """A variable's attributes: those of the variable itself, and those FMI 2 writes on its
    type element (FMI 3 writes both on one element)."""
    own = {"name": v.name, "valueReference": str(v.vr), "description": v.description,
           "causality": v.causality, "variability": v.variability}
    if v.causality == "output":
        own["initial"] = "exact"  # zero until the first step
    typed: dict[str, str] = {}
    if v.unit and v.kind == "Real":
        typed["unit"] = v.unit
    start = v.start if v.start is not None else (False if v.kind == "Boolean" else 0)
    typed["start"] = _number(start if v.kind != "Real" else float(start))
    return own, typed | _limits(v)


def fmi2(identifier: str, guid: str, description: str, tool: str, step: float,
         variables: list[Variable], sources: list[str]) -> str:
    root = _head("2.0", identifier, guid, description, tool)
    cs = ET.SubElement(root, "CoSimulation", modelIdentifier=identifier,
                       canHandleVariableCommunicationStepSize="false",
                       canGetAndSetFMUstate="true", canSerializeFMUstate="true",
                       providesDirectionalDerivative="false")
    files = ET.SubElement(cs, "SourceFiles")
    for name in sources:
        ET.SubElement(files, "File", name=name)
    mv = _common(root, variables, step)
    for v in variables:
        own, typed = _attributes(v)
        ET.SubElement(ET.SubElement(mv, "ScalarVariable", own), v.kind, typed)
    out = ET.SubElement(ET.SubElement(root, "ModelStructure"), "Outputs")
    for k, v in enumerate(variables, start=1):  # FMI 2 indexes ModelVariables from 1
        if v.causality == "output":
            ET.SubElement(out, "Unknown", index=str(k))
    return _text(root)


_FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def fmi3(identifier: str, token: str, description: str, tool: str, step: float,
         variables: list[Variable]) -> str:
    root = _head("3.0", identifier, token, description, tool)
    ET.SubElement(root, "CoSimulation", modelIdentifier=identifier,
                  canHandleVariableCommunicationStepSize="false",
                  fixedInternalStepSize=repr(step), canGetAndSetFMUState="true",
                  canSerializeFMUState="true", providesDirectionalDerivatives="false",
                  hasEventMode="false")
    mv = _common(root, variables, step)
    ET.SubElement(mv, "Float64", name="time", valueReference=str(len(variables)),
                  causality="independent", variability="continuous", unit="s",
                  description="simulation time")
    for v in variables:
        own, typed = _attributes(v)
        ET.SubElement(mv, _FMI3_TYPE[v.kind], own | typed)
    ms = ET.SubElement(root, "ModelStructure")
    for v in variables:
        if v.causality == "output":
            ET.SubElement(ms, "Output", valueReference=str(v.vr))
    return _text(root)


def build_description(identifier: str, sources: list[str], defines: list[str]) -> str:
    """FMI 3's sources/buildDescription.xml: what to compile, with which definitions."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    conf = ET.SubElement(root, "BuildConfiguration", modelIdentifier=identifier)
    fs = ET.SubElement(conf, "SourceFileSet", language="C99")
    for name in sources:
        ET.SubElement(fs, "SourceFile", name=name)
    for d in defines:
        name, _, value = d.partition("=")
        ET.SubElement(fs, "PreprocessorDefinition", {"name": name} | (
            {"value": value} if value else {}))
    return _text(root)
