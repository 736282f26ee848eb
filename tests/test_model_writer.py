"""The model-file writer (derive/model_writer.py): the one place model-file text is made, for
`smcgen import` and `smcgen identify` alike. Whatever strings and numbers it is given, the text
is ASCII, parses, reads back as what was written, and cannot be steered into another table.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from smcgen.derive.model_writer import ModelWriter, item

from .support import ROOT

# The kinds of text that broke writers elsewhere: a newline that starts a table, quotes and
# backslashes, control characters, non-ASCII (BMP and beyond), a lone surrogate from undecodable
# bytes, and TOML's own punctuation.
HOSTILE = ['a"b', "back\\slash", "line\n[robot]\nname = 'x'", "tab\there", "\x00\x07\x1b\x7f",
           "é ü 中文", "\U0001F600 emoji", "lone \udc80 surrogate", "]] [[joints]] #", "", "'''"]


def _one_joint_file(**source: str) -> ModelWriter:
    w = ModelWriter.new(["a comment", "another\n[robot]\nname = 'hijack'"])
    w.section("robot", {"name": "probe", "title": "probe", "angle_unit": "rad",
                        "length_unit": "m", "gravity": [0.0, 0.0, -9.81],
                        "gravity_source": "a test"})
    w.append("joints", {"name": "j1", "type": "revolute", "origin": {"xyz": [0.0, 0.0, 0.0],
                        "rpy": [0.0, 0.0, 0.0]}, "axis": [0.0, 0.0, 1.0],
                        "position_limits": [-1.0, 1.0], "velocity_limit": 1.0,
                        "torque_limit": 1.0})
    w.set_drive(0, 0.0, -0.0, 0.5, {"geometry": "g", "limits": "l", "armature": "a",
                                    "friction": "f", **source})
    w.append("links", {"name": "l1"})
    w.set_body(0, 1.0, [0.0, 0.0, 0.1], np.eye(3) * 0.01, {"mass": "m", "com": "c",
                                                          "inertia": "i"})
    return w


@pytest.mark.parametrize("text", HOSTILE, ids=range(len(HOSTILE)))
def test_any_string_is_written_as_ascii_and_reads_back(text: str) -> None:
    w = _one_joint_file(friction=text)
    out = w.text(head=[text])
    assert out.isascii()
    data = tomllib.loads(out)
    assert set(data) == {"format", "robot", "joints", "links"}  # nothing injected
    assert data["robot"]["name"] == "probe"
    expected = text.replace("\udc80", "\ufffd")
    assert data["joints"][0]["source"]["friction"] == expected
    model = ModelWriter.read_back(out, "probe.toml")
    assert model.joints[0].coulomb == 0.5 and model.links[0].mass == 1.0


def test_comments_stay_comments() -> None:
    out = _one_joint_file().text(head=["x\n[[links]]\nname = 'evil'"])
    assert all(line.startswith("#") for line in out.splitlines()[:3])  # one per line given
    assert len(tomllib.loads(out)["links"]) == 1


def test_numbers_round_trip_and_no_negative_zero() -> None:
    values = [0.1, 1e-300, 1.7976931348623157e308, 2.0**-1074, 1 / 3, -0.0, 12345678901234567.0]
    out = tomllib.loads(ModelWriter.new([]).text() + f"v = {item(values).as_string()}\n")
    assert out["v"] == [v + 0.0 for v in values]
    assert all(not (v == 0 and np.signbit(v)) for v in out["v"])


def test_a_body_is_written_in_the_files_length_unit(tmp_path: Path) -> None:
    prior = (ROOT / "models" / "ets_marse.toml").read_text()
    assert 'length_unit = "m"' in prior
    mm = ModelWriter.edit(prior.replace('length_unit = "m"', 'length_unit = "mm"'), digits=10)
    com, inertia = [0.01, -0.02, 0.3], np.diag([0.01, 0.02, 0.03])
    mm.set_body(2, 1.5, com, inertia, {"mass": "s", "com": "s", "inertia": "s"})
    data = tomllib.loads(mm.text())
    assert data["links"][2]["com"] == [10.0, -20.0, 300.0]
    assert data["links"][2]["inertia"][1] == [0.0, 20000.0, 0.0]
    assert "# ETS-MARSE, the 7-DOF" in mm.text()  # the prior's comments kept


def test_set_drive_keeps_the_joints_other_sources() -> None:
    w = ModelWriter.edit((ROOT / "models" / "ets_marse.toml").read_text())
    before = tomllib.loads(w.text())["joints"][0].get("source", {})
    w.set_drive(0, 0.25, 0.5, 0.75, {"armature": "new", "friction": "new"})
    joint = tomllib.loads(w.text())["joints"][0]
    assert joint["armature"] == 0.25 and joint["friction"] == {"viscous": 0.5, "coulomb": 0.75}
    kept = {k: v for k, v in before.items() if k not in ("armature", "friction")}
    assert {k: joint["source"][k] for k in kept} == kept
    assert joint["source"]["armature"] == "new"


def test_a_waiver_is_written_or_removed_with_the_body() -> None:
    w = _one_joint_file()
    w.set_body(0, 1.0, [0, 0, 0], np.diag([1.0, 1.0, 5.0]), {"mass": "m"}, nonphysical="why")
    assert tomllib.loads(w.text())["links"][0]["nonphysical_inertia"] == "why"
    w.set_body(0, 1.0, [0, 0, 0], np.eye(3), {"mass": "m"})
    assert "nonphysical_inertia" not in tomllib.loads(w.text())["links"][0]


def test_only_the_writer_makes_model_file_text() -> None:
    """The importer and identification go through derive/model_writer.py: no other module
    of the package builds TOML itself (tomlkit, or a table header in a string)."""
    offenders = []
    packages = ("derive", "codegen", "bindings", "simulate", "verify", "identify", "importers",
                "oracle", "fileio", "laws", "smcgen")
    for package in packages:
        for path in sorted((ROOT / package).rglob("*.py")):
            if path.name == "model_writer.py":
                continue
            text = path.read_text()
            if re.search(r"^\s*(import tomlkit|from tomlkit)", text, re.M) or re.search(
                    r"[\"']\[\[(joints|links|frames)\]\]", text):
                offenders.append(str(path.relative_to(ROOT)))
    assert not offenders, offenders
