"""The identified model file: the prior file with its inertial and friction numbers replaced.

The prior is edited with tomlkit, so its comments, geometry, limits and controller stay as they
were; every link's mass, com and inertia and every joint's armature and friction are written
from the identified full parameters (joint frames -> link frames, about the COM, in the file's
length unit) with a `source` that names the data file and the method, or says that the value
is the prior's because the data cannot tell it. The text is read back by the model reader
before it replaces anything, so a file that exists is always a valid model.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pinocchio as pin
import tomlkit
from smcgen.derive.kinematics import build_chain
from smcgen.derive.model import load_model
from smcgen.derive.names import file_label
from smcgen.derive.regressor import PARAMS_PER_JOINT
from smcgen.derive.robot import RobotModel
from smcgen.fileio.atomic import replace_file

from .estimate import Estimate

_LENGTH = {"m": 1.0, "mm": 1e-3}
# which full parameters (derive/regressor.py) a link's fields are made of (com = h / m)
_LINK_FIELDS = {"mass": range(0, 1), "com": range(0, 4), "inertia": range(0, 10)}


def _num(x: float) -> float:
    return float(f"{x:.10g}") + 0.0  # ten digits: far below any standard deviation; no -0.0


def link_bodies(model: RobotModel, theta: np.ndarray) -> list[pin.Inertia]:
    """Each link's body in its link frame from the full parameters (joint frames)."""
    chain = build_chain(model)
    out = []
    for i in range(model.n):
        t = theta[PARAMS_PER_JOINT * i:PARAMS_PER_JOINT * (i + 1)]
        m, h, (ixx, ixy, ixz, iyy, iyz, izz) = t[0], t[1:4], t[4:10]
        body = pin.Inertia.FromDynamicParameters(np.array([m, *h, ixx, ixy, iyy, ixz, iyz, izz]))
        out.append(pin.SE3(chain.to_link[i].R, chain.to_link[i].p).actInv(body))
    return out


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
    prior_text = Path(model.path).read_text()
    doc = tomlkit.parse(prior_text)
    unit = _LENGTH[str(doc["robot"].get("length_unit", "m"))]
    data_name = file_label(Path(data_file).name)  # it reaches comments and sources
    digest = hashlib.sha256(Path(data_file).read_bytes()).hexdigest()[:16]
    method = (f"identified from {data_name} by smcgen identify (weighted least squares on "
              f"{est.base.size} base parameters, physically consistent fit)")
    bodies = link_bodies(model, est.theta)
    for i, (link, body) in enumerate(zip(doc["links"], bodies, strict=True)):
        link["mass"] = _num(body.mass)
        link["com"] = [_num(c / unit) for c in body.lever]
        rows = tomlkit.array()
        for r in range(3):
            rows.append([_num(body.inertia[r, c] / unit**2) for c in range(3)])
        link["inertia"] = rows
        if "nonphysical_inertia" in link:
            del link["nonphysical_inertia"]
        src = tomlkit.inline_table()
        src.update({field: _source(est, i, idx, method, data_name)
                    for field, idx in _LINK_FIELDS.items()})
        link["source"] = src
    for i, joint in enumerate(doc["joints"]):
        t = est.theta[PARAMS_PER_JOINT * i:PARAMS_PER_JOINT * (i + 1)]
        joint["armature"] = _num(t[10])
        fr = tomlkit.inline_table()
        fr.update({"viscous": _num(t[11]), "coulomb": _num(t[12])})
        joint["friction"] = fr
        src = joint.get("source")
        new = tomlkit.inline_table()
        if isinstance(src, dict):
            new.update({k: v for k, v in src.items() if k not in ("armature", "friction")})
        new["armature"] = _source(est, i, range(10, 11), method, data_name)
        new["friction"] = _source(est, i, range(11, 13), method, data_name)
        joint["source"] = new
    doc["robot"]["name"] = name
    head = (f"# Identified by smcgen identify from {data_name} (sha256 {digest}) with the prior "
            f"{file_label(Path(model.path).name)}:\n# inertial and friction numbers below come "
            "from the data where it determines them; each source says which.\n# The comments "
            "that follow are the prior file's.\n")
    return head + tomlkit.dumps(doc)


def write_identified(model: RobotModel, est: Estimate, data_file: str, out: Path,
                     name: str) -> RobotModel:
    """Write the identified file to `out` after reading the text back as a model."""
    text = identified_text(model, est, data_file, name)
    # Read back from memory, named as the output (no scratch file beside it): a ModelError
    # names the field of the file the user asked for.
    identified = load_model(out, text.encode("utf-8"))
    replace_file(out, text)
    return identified
