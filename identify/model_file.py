"""The identified model file: the prior file with its inertial and friction numbers replaced.

The prior is edited through the model-file writer (derive/model_writer.py), so its comments,
geometry, limits and controller stay as they were; every link's mass, com and inertia and every
joint's armature and friction are written from the identified full parameters (joint frames ->
link frames, about the COM, in the file's length unit) with a `source` that names the data file
and the method, or says that the value is the prior's because the data cannot tell it. The text
is read back by the model reader before it replaces anything, so a file that exists is always a
valid model.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from smcgen.derive.model_writer import ModelWriter
from smcgen.derive.names import file_label
from smcgen.derive.parameters import link_bodies
from smcgen.derive.regressor import PARAMS_PER_JOINT
from smcgen.derive.robot import RobotModel
from smcgen.fileio.atomic import replace_file

from .estimate import Estimate

# which full parameters (derive/regressor.py) a link's fields are made of (com = h / m)
_LINK_FIELDS = {"mass": range(0, 1), "com": range(0, 4), "inertia": range(0, 10)}


DIGITS = 10  # significant digits written: far below any standard deviation


def _source(est: Estimate, i: int, idx: range, method: str, data_name: str) -> str:
    """The source of one field (mass, com, inertia, armature, friction) of joint/link i: which
    of its parameters the data determine and which keep (or moved from) the prior value."""
    from smcgen.derive.regressor import PARAMETER_NAMES

    status = est.status()
    groups: dict[str, list[str]] = {"identified": [], "prior": [], "moved": []}
    for k in idx:
        groups[status[PARAMS_PER_JOINT * i + k]].append(PARAMETER_NAMES[k])
    parts = []
    if groups["identified"]:
        parts.append(f"{method}: {' '.join(groups['identified'])}")
    if groups["prior"]:
        parts.append(f"prior value, not identifiable from {data_name}: "
                     + " ".join(groups["prior"]))
    if groups["moved"]:
        parts.append(f"prior moved for physical consistency, not identifiable alone from "
                     f"{data_name}: " + " ".join(groups["moved"]))
    return "; ".join(parts)


def identified_text(model: RobotModel, est: Estimate, data_file: str, name: str) -> str:
    """The identified model file as text (module docstring)."""
    doc = ModelWriter.edit(Path(model.path).read_text(), digits=DIGITS)
    data_name = file_label(Path(data_file).name)  # it reaches comments and sources
    digest = hashlib.sha256(Path(data_file).read_bytes()).hexdigest()[:16]
    method = (f"identified from {data_name} by smcgen identify (weighted least squares on "
              f"{est.base.size} base parameters, physically consistent fit)")
    for i, body in enumerate(link_bodies(model, est.theta)):
        doc.set_body(i, body.mass, body.lever, body.inertia,
                     {field: _source(est, i, idx, method, data_name)
                      for field, idx in _LINK_FIELDS.items()})
    for i in range(model.n):
        t = est.theta[PARAMS_PER_JOINT * i:PARAMS_PER_JOINT * (i + 1)]
        doc.set_drive(i, t[10], t[11], t[12], {
            "armature": _source(est, i, range(10, 11), method, data_name),
            "friction": _source(est, i, range(11, 13), method, data_name)})
    doc.set("robot", "name", name)
    return doc.text(head=[
        f"Identified by smcgen identify from {data_name} (sha256 {digest}) with the prior "
        f"{file_label(Path(model.path).name)}:",
        "inertial and friction numbers below come from the data where it determines them; "
        "each source says which.",
        "The comments that follow are the prior file's."])


def write_identified(model: RobotModel, est: Estimate, data_file: str, out: Path,
                     name: str) -> RobotModel:
    """Write the identified file to `out` after reading the text back as a model."""
    text = identified_text(model, est, data_file, name)
    # Read back from memory, named as the output (no scratch file beside it): a ModelError
    # names the field of the file the user asked for.
    identified = ModelWriter.read_back(text, out)
    replace_file(out, text)
    return identified
