"""The one writer of model files; derive/model.py's reader is the schema it writes to.

`smcgen import` builds a new file with it (importers/urdf.py) and `smcgen identify` edits a
prior one, keeping its comments, geometry, limits and controller (identify/model_file.py). Both
set a link's body and a joint's drive through the same two methods, so the fields, their units
and the sources beside them are written one way.

Text goes through tomlkit. Every string is escaped to ASCII (names.toml_string: no control
character, no lone surrogate, nothing a TOML reader could take for the end of a line); every
comment is printable ASCII (names.comment_text); every number is written shortest-round-trip,
with -0.0 as 0.0. `read_back` loads the text with the reader before anyone writes it to disk,
so no writer produces a file the reader refuses.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import tomlkit
from tomlkit.items import AoT, Table

from .model import load_model
from .names import comment_text, toml_string
from .robot import RobotModel

FORMAT = 1  # the model file's `format`
LENGTH_SCALE = {"m": 1.0, "mm": 1e-3}  # metres per length unit


def item(value: Any) -> Any:
    """A tomlkit item of a plain value: strings escaped to ASCII, floats without -0.0, lists as
    arrays, mappings as inline tables (nested as deep as they come)."""
    if isinstance(value, int):  # bool too
        return value
    if isinstance(value, float):
        return float(value) + 0.0
    if isinstance(value, str):
        return tomlkit.string(toml_string(value)[1:-1], escape=False)
    if isinstance(value, Mapping):
        table = tomlkit.inline_table()
        for key, v in value.items():
            table[key] = item(v)
        return table
    if isinstance(value, Sequence):
        array = tomlkit.array()
        for v in value:
            array.append(item(v))
        return array
    return item(float(value))  # numpy scalars


class ModelWriter:
    """A model file being written: new (`new`) or a prior one edited (`edit`)."""

    def __init__(self, doc: tomlkit.TOMLDocument, digits: int | None = None) -> None:
        self.doc = doc
        self.digits = digits

    @classmethod
    def new(cls, comments: Sequence[str], digits: int | None = None) -> ModelWriter:
        """An empty file after its comment lines. `digits`: the significant digits a body's
        and a drive's numbers are rounded to, in the file's units (None: all of them)."""
        doc = tomlkit.document()
        for line in comments:
            doc.add(tomlkit.comment(comment_text(line)))
        doc["format"] = FORMAT
        return cls(doc, digits)

    @classmethod
    def edit(cls, text: str, digits: int | None = None) -> ModelWriter:
        return cls(tomlkit.parse(text), digits)

    def _number(self, x: float) -> float:
        return float(f"{x:.{self.digits}g}") if self.digits is not None else float(x)

    @property
    def length_scale(self) -> float:
        """Metres per length unit of the file (its com and inertia are written in it)."""
        return LENGTH_SCALE[str(self.doc.get("robot", {}).get("length_unit", "m"))]

    def section(self, name: str, fields: Mapping[str, Any]) -> Table:
        """A [name] table of fields, after the ones already written."""
        self.doc.add(tomlkit.nl())
        table = tomlkit.table()
        for key, value in fields.items():
            table[key] = item(value)
        self.doc[name] = table
        return table

    def append(self, name: str, fields: Mapping[str, Any]) -> Table:
        """One more [[name]] entry (joints, links, frames), fields in the order given."""
        if name not in self.doc:
            self.doc.add(tomlkit.nl())
            self.doc[name] = tomlkit.aot()
        array = self.doc[name]
        assert isinstance(array, AoT)
        table = tomlkit.table()
        for key, value in fields.items():
            table[key] = item(value)
        array.append(table)
        return table

    def set(self, section: str, key: str, value: Any) -> None:
        self.doc[section][key] = item(value)

    def set_body(self, link: int, mass: float, com: Sequence[float],
                 inertia: Sequence[Sequence[float]], source: Mapping[str, str],
                 nonphysical: str | None = None) -> None:
        """Link `link`'s body: mass (kg), com (m) and inertia about the COM (kg m^2) in its link
        frame, written in the file's length unit, with the source of each field. `nonphysical`
        waives the triangle inequality (the reason why); without it any old waiver goes."""
        table = self.doc["links"][link]
        scale = self.length_scale
        num = self._number
        table["mass"] = item(num(mass))
        table["com"] = item([num(c / scale) for c in com])
        table["inertia"] = item([[num(v / scale**2) for v in row] for row in inertia])
        if "nonphysical_inertia" in table:
            del table["nonphysical_inertia"]
        if nonphysical is not None:
            table["nonphysical_inertia"] = item(nonphysical)
        table["source"] = item(dict(source))

    def set_drive(self, joint: int, armature: float, viscous: float, coulomb: float,
                  source: Mapping[str, str]) -> None:
        """Joint `joint`'s drive: armature and friction, with their sources; a source the
        joint already has for another field (geometry, limits) is kept."""
        table = self.doc["joints"][joint]
        num = self._number
        table["armature"] = item(num(armature))
        table["friction"] = item({"viscous": num(viscous), "coulomb": num(coulomb)})
        old = table.get("source")
        merged = {k: str(v) for k, v in old.items()} if isinstance(old, Mapping) else {}
        merged.update(source)
        table["source"] = item(merged)

    def text(self, head: Sequence[str] = ()) -> str:
        """The file's text, with comment lines `head` before the document's own."""
        lines = "".join(f"# {comment_text(line)}\n" for line in head)
        return lines + tomlkit.dumps(self.doc)

    @staticmethod
    def read_back(text: str, path: str | Path) -> RobotModel:
        """The text as the reader sees it, named as the file it will be (a ModelError names
        that file's field)."""
        return load_model(path, text.encode("utf-8"))

