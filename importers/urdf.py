"""URDF in, a model file out: `smcgen import URDF [--base LINK] [--tip LINK] -o MODEL.toml`.

The URDF is read by ROS's own parser (urdf_parser_py), which keeps every <origin> as the numbers
the file wrote; the tree is checked here (one root, one parent per link, no floating or planar
joint, no mimic joint on the chain), because Pinocchio's parser passes several defects silently
(a NaN mass becomes no inertial, a link with two parents is accepted, an axis is normalised).
Fixed joints are folded into the body they hang on, the way Pinocchio's parser does it (the
child's inertial moved into the parent body, the child kept as a named frame), in exact
arithmetic: the URDF's decimals become rationals, composed exactly and rounded once
(kinematics.to_float), so the output is the same on every machine. A joint with no fixed joint
before it keeps the URDF's xyz and rpy verbatim. Pinocchio's parser is the oracle the tests hold
the result to, not a step of the import.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import sympy as sp
from smcgen.derive.errors import ModelError
from smcgen.derive.files import read_text
from smcgen.derive.joints import MOVING_URDF_TYPES, kind_of_urdf
from smcgen.derive.kinematics import Placement, origin_placement, skew, to_float
from smcgen.derive.model import violates_triangle
from smcgen.derive.model_writer import ModelWriter
from smcgen.derive.names import file_label, robot_name_problem
from smcgen.derive.robot import Origin
from smcgen.derive.tables import float_range_problem
from smcgen.fileio.atomic import replace_file

from smcgen import __version__

# An rpy this close to a multiple of pi/2 but not on it is a rounded right angle (1.5708 is
# 3.7e-6 rad off): kept as written, and named, since it makes regrouped parameters barely
# distinct for identification.
NEAR_RIGHT_ANGLE = 1e-4
MAX_URDF_BYTES = 64 << 20  # meshes live in other files; a URDF of this size is not one
_MOVING = MOVING_URDF_TYPES
AXIS_TOLERANCE = 1e-9


@dataclass
class _Body:
    """Inertial of one chain body in its link frame, exact, with the links folded into it."""

    links: list[str]
    mass: sp.Expr = field(default_factory=lambda: sp.Integer(0))
    first_moment: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))
    inertia_origin: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 3))  # about the origin

    def add(self, mass: sp.Expr, com: sp.Matrix, inertia_com: sp.Matrix) -> None:
        sk = skew(com)
        self.mass += mass
        self.first_moment += mass * com
        self.inertia_origin += inertia_com - mass * sk * sk

    def com_and_inertia(self) -> tuple[sp.Matrix, sp.Matrix]:
        com = self.first_moment / self.mass
        sk = skew(com)
        return com, self.inertia_origin + self.mass * sk * sk


@dataclass(frozen=True)
class ImportedModel:
    """The model file's text and what the import did (for the summary and the tests)."""

    text: str
    name: str
    joints: tuple[str, ...]  # URDF names of the chain's joints, in order
    links: tuple[str, ...]  # URDF names of the chain's links
    frames: tuple[tuple[str, str], ...]  # (model name, URDF link name) of every extra frame
    tool: str  # model name of the tool frame
    merged: tuple[str, ...]  # URDF links folded into a chain body or into the base
    locked: tuple[str, ...]  # moving joints off the chain, locked at 0 (with --tip)
    supplied: tuple[str, ...] = ()  # joints whose drive limits came from --effort/--velocity
    nonphysical: tuple[str, ...] = ()  # links whose URDF inertia breaks the triangle inequality
    near_right_angles: tuple[str, ...] = ()  # joints whose rpy is a rounding off a right angle


class _Urdf:
    """The parsed URDF with the checks a chain needs; every failure names the element."""

    def __init__(self, file: str) -> None:
        self.file = file
        text = _read(file)
        try:
            from urdf_parser_py import xml_reflection
            from urdf_parser_py.urdf import URDF
        except ImportError:  # pragma: no cover - installed by setup.sh
            raise ModelError(file, "(urdf)",
                             "urdf_parser_py is not installed: run ./setup.sh") from None
        xml_reflection.core.on_error = lambda _msg: None  # unknown tags (gazebo, ...) are fine
        try:
            self.robot = URDF.from_xml_string(text)
        except Exception as exc:  # the parser raises several types for malformed XML
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ModelError(file, "(urdf)", f"not a readable URDF: {first}") from None
        # A name given twice is refused, as urdfdom and Pinocchio refuse it: keeping either
        # element (the parser keeps the last link) would import a robot the file does not say.
        for kind, items in (("link", self.robot.links), ("joint", self.robot.joints)):
            seen: set[str] = set()
            for item in items:
                if item.name in seen:
                    raise self.fail(f"{kind} '{item.name}'", f"two <{kind}> elements have this "
                                    "name: a URDF names each once")
                seen.add(item.name)
        self.links = {lk.name: lk for lk in self.robot.links}
        self.children: dict[str, list] = {name: [] for name in self.links}
        parent_of: dict[str, str] = {}
        for j in self.robot.joints:
            for role, link in (("parent", j.parent), ("child", j.child)):
                if link not in self.links:
                    raise self.fail(f"joint '{j.name}'", f"{role} link '{link}' does not exist")
            if j.child in parent_of:
                raise self.fail(f"link '{j.child}'", "has two parent joints, "
                                f"'{parent_of[j.child]}' and '{j.name}': a URDF is a tree "
                                "(loops are not allowed)")
            parent_of[j.child] = j.name
            self.children[j.parent].append(j)
        roots = [name for name in self.links if name not in parent_of]
        if len(roots) != 1:
            raise self.fail("(tree)", "no root link: the joints form a loop" if not roots
                            else f"several root links ({', '.join(roots)}): not one tree")
        self.root = roots[0]
        self.joint_of = {j.child: j for j in self.robot.joints}
        reached = set(self._subtree(self.root))
        if len(reached) != len(self.links):
            loop = sorted(set(self.links) - reached)
            raise self.fail(f"link '{loop[0]}'", "is part of a loop (unreachable from the root)")

    def fail(self, where: str, reason: str) -> ModelError:
        return ModelError(self.file, where, reason)

    def _subtree(self, link: str) -> list[str]:
        out, stack = [], [link]
        while stack:
            name = stack.pop()
            out.append(name)
            stack += [j.child for j in self.children[name]]
        return out

    def path(self, top: str, bottom: str) -> list:
        """Joints from link `top` down to link `bottom` (top must be an ancestor)."""
        joints = []
        link = bottom
        while link != top:
            j = self.joint_of.get(link)
            if j is None:
                raise self.fail("--tip", f"link '{bottom}' does not hang below '{top}'")
            joints.append(j)
            link = j.parent
        return joints[::-1]


def _read(file: str) -> str:
    return read_text(file, MAX_URDF_BYTES, "a URDF")


def _exact(value: object, where: str, file: str) -> sp.Rational:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ModelError(file, where, f"expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ModelError(file, where, f"must be finite, got {value!r}")
    problem = float_range_problem(float(value))  # the model reader's bound, before any use
    if problem:
        raise ModelError(file, where, problem)
    return sp.Rational(repr(float(value)))


def _origin(pose: object, where: str, file: str) -> Origin:
    xyz = getattr(pose, "xyz", None) or [0.0, 0.0, 0.0]
    rpy = getattr(pose, "rpy", None) or [0.0, 0.0, 0.0]
    return Origin(tuple(_exact(v, f"{where} <origin xyz>", file) for v in xyz),  # type: ignore[arg-type]
                  tuple(_exact(v, f"{where} <origin rpy>", file) for v in rpy))  # type: ignore[arg-type]


def _inertial(link: object, file: str) -> tuple[sp.Expr, sp.Matrix, sp.Matrix] | None:
    """(mass, COM, inertia about the COM) in the link frame, or None without <inertial>."""
    inertial = getattr(link, "inertial", None)
    if inertial is None:
        return None
    where = f"link '{link.name}' <inertial>"  # type: ignore[attr-defined]
    mass = _exact(inertial.mass, f"{where} <mass>", file)
    if mass < 0:
        raise ModelError(file, f"{where} <mass>", f"must not be negative, got {float(mass):g}")
    o = _origin(inertial.origin, where, file)
    pl = origin_placement(o)
    i = inertial.inertia
    if i is None:
        raise ModelError(file, f"{where} <inertia>", "missing")
    vals = {k: _exact(getattr(i, k), f"{where} <inertia {k}>", file)
            for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    local = sp.Matrix([[vals["ixx"], vals["ixy"], vals["ixz"]],
                       [vals["ixy"], vals["iyy"], vals["iyz"]],
                       [vals["ixz"], vals["iyz"], vals["izz"]]])
    R = sp.Matrix(pl.R_exact)
    return mass, sp.Matrix(pl.p_exact), R * local * R.T


def _ident(name: str) -> str:
    out = re.sub(r"[^a-z0-9_]", "_", name.lower())
    return out if re.match(r"[a-z]", out) else f"x_{out}"


def _unique(raw: str, taken: set[str]) -> str:
    out, k = _ident(raw), 2
    while out in taken:
        out, k = f"{_ident(raw)}_{k}", k + 1
    taken.add(out)
    return out


def _rpy(R: sp.MatrixBase) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of an exact rotation, in software arithmetic (same on every CPU)."""
    import mpmath

    with mpmath.workdps(40):
        m = [[mpmath.mpf(str(sp.N(R[i, j], 45))) for j in range(3)] for i in range(3)]
        pitch = mpmath.atan2(-m[2][0], mpmath.sqrt(m[0][0] ** 2 + m[1][0] ** 2))
        if abs(mpmath.cos(pitch)) < mpmath.mpf("1e-30"):
            roll, yaw = mpmath.atan2(-m[1][2], m[1][1]), mpmath.mpf(0)
        else:
            roll, yaw = mpmath.atan2(m[2][1], m[2][2]), mpmath.atan2(m[1][0], m[0][0])
        return float(roll), float(pitch), float(yaw)


def _origin_fields(pl: Placement, verbatim: Origin | None) -> dict[str, list[float]]:
    """The joint's or frame's origin as written: the URDF's own numbers when nothing was
    composed into it, else the composed placement's."""
    if verbatim is not None:
        return {"xyz": [to_float(v) for v in verbatim.xyz],
                "rpy": [to_float(v) for v in verbatim.rpy]}
    return {"xyz": [to_float(v) for v in pl.p_exact], "rpy": list(_rpy(pl.R_exact))}


@dataclass
class _Tree:
    """The URDF's tree below the base as a serial chain: the moving joints in order, a body
    per moving joint (the links fixed to it folded in), the fixed links kept as frames."""

    bodies: list[_Body] = field(default_factory=list)
    chain: list[tuple] = field(default_factory=list)  # (joint, placement, verbatim origin|None)
    frames: list[tuple[str, int, Placement]] = field(default_factory=list)  # (link, carrier
    #   body, link -> frame)
    merged: list[str] = field(default_factory=list)
    locked: list[str] = field(default_factory=list)  # off the chain to --tip: held at q = 0


def import_urdf(path: str | Path, base: str | None = None, tip: str | None = None,
                name: str | None = None, gravity: Sequence[float] | None = None,
                effort: float | None = None, velocity: float | None = None) -> ImportedModel:
    """Read a URDF and return the model file's text (validated by the model loader).
    `gravity` (m/s^2, in the base link's axes) replaces the default: URDF has none, and ROS
    takes 9.81 down the root link's -z. `effort` and `velocity` stand in for the drive limits
    a joint's URDF lacks (absent, or 0 as ROS-Industrial writes)."""
    file = str(path)
    for option, value in (("--effort", effort), ("--velocity", velocity)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ModelError(option, "(option)", f"must be a positive limit, got {value:g}")
    u = _Urdf(file)
    base, on_chain = _base_and_chain(u, base, tip)
    robot_name = name or _ident(u.robot.name or "robot")
    problem = robot_name_problem(robot_name)
    if problem:
        raise u.fail("robot name", f"'{robot_name}' {problem}; choose one with --name")
    label = file_label(Path(file).name)  # it goes into a TOML comment and sources
    tree = _Tree()
    _walk(u, tree, on_chain, base, -1, Placement.identity(), True)
    chain, frames = tree.chain, tree.frames
    if not chain:
        raise u.fail("(tree)", f"no revolute, continuous or prismatic joint below '{base}'")
    if tip is not None and tip not in [j.child for j, _, _ in chain] + [f[0] for f in frames]:
        raise u.fail("--tip", f"link '{tip}' is not below the base link '{base}'")

    # Names: lowercase identifiers, unique; the URDF's own names stay in the sources.
    bodies_taken: set[str] = set()  # links and frames share one namespace, joints another
    link_names = [_unique(j.child, bodies_taken) for j, _, _ in chain]
    frame_names = [_unique(f[0], bodies_taken) for f in frames]
    joints_taken: set[str] = set()
    joint_names = [_unique(j.name, joints_taken) for j, _, _ in chain]

    tool_index = _tool(frames, frame_names, link_names, chain, tip)
    sha = hashlib.sha256(Path(file).read_bytes()).hexdigest()
    doc = ModelWriter.new([
        f"Imported by smcgen {__version__} from {label} (sha256 {sha[:16]}) by `smcgen import`;",
        f"base link '{base}', {len(chain)} joints to '{chain[-1][0].child}'."
        + (f" Locked at 0 (off the chain to '{tip}'): {', '.join(tree.locked)}."
           if tree.locked else ""),
        "Fixed joints are folded into the body they hang on (as Pinocchio's parser does) and",
        "their child links kept as frames. A dynamics-only model: add a [controller] section",
        "(see the README) to generate the controller too. URDF has no armature: set it."])
    if gravity is not None:
        g = [float(_exact(v, "--gravity", file)) for v in gravity]
        g_source = "given to smcgen import (URDF has no gravity)"
    else:
        g = _gravity(u, base)
        g_source = (f"URDF has no gravity: 9.81 m/s^2 along -z of the root link '{u.root}' "
                    "(ROS REP 103), in the axes of the base link")
    doc.section("robot", {"name": robot_name, "title": _title(u.robot.name or robot_name),
                          "angle_unit": "rad", "length_unit": "m", "gravity": g,
                          "gravity_source": g_source})
    supplied, near = _write_joints(doc, u, chain, joint_names, label, (effort, velocity))
    nonphysical = _write_links(doc, u, tree.bodies, chain, link_names, label)
    _write_frames(doc, frames, frame_names, link_names, tool_index, label)
    text = doc.text()
    _validate(text, file, robot_name)
    tool = frame_names[tool_index] if tool_index is not None else link_names[-1]
    return ImportedModel(text=text, name=robot_name,
                         joints=tuple(j.name for j, _, _ in chain),
                         links=tuple(j.child for j, _, _ in chain),
                         frames=tuple(zip(frame_names, (f[0] for f in frames), strict=True)),
                         tool=tool, merged=tuple(tree.merged), locked=tuple(tree.locked),
                         supplied=tuple(supplied), nonphysical=tuple(nonphysical),
                         near_right_angles=tuple(near))


def _base_and_chain(u: _Urdf, base: str | None, tip: str | None) -> tuple[str, set[str] | None]:
    """The base link (the root unless given; nothing may move between them) and, with --tip,
    the moving joints on the path to it (None: the whole tree, which must not branch)."""
    base = base or u.root
    if base not in u.links:
        raise u.fail("--base", f"no link named '{base}' in the URDF")
    for j in u.path(u.root, base):
        if j.type != "fixed":
            raise u.fail("--base", f"link '{base}' moves: joint '{j.name}' ({j.type}) lies "
                         f"between it and the root link '{u.root}'")
    if tip is not None and tip not in u.links:
        raise u.fail("--tip", f"no link named '{tip}' in the URDF")
    return base, ({j.name for j in u.path(base, tip) if j.type != "fixed"} if tip else None)


def _walk(u: _Urdf, tree: _Tree, on_chain: set[str] | None, link: str, carrier: int,
          T: Placement, plain: bool) -> None:
    """Below `link` (on body `carrier`, at T from it; `plain`: no fixed joint since the last
    moving one): a moving joint starts a body, a fixed one folds its link into the carrier."""
    file = u.file
    moving = [j for j in u.children[link] if j.type in _MOVING
              and (on_chain is None or j.name in on_chain)]
    if on_chain is None and len([j for j in u.children[link] if _moves_below(u, j)]) > 1:
        names = ", ".join(j.name for j in u.children[link] if _moves_below(u, j))
        raise u.fail(f"link '{link}'", f"branches into several moving chains ({names}): pass "
                     "--tip LINK to import the chain to one link (the other branches are "
                     "locked at zero and folded in)")
    for j in u.children[link]:
        where = f"joint '{j.name}'"
        if j.type in ("floating", "planar"):
            raise u.fail(where, f"is '{j.type}': smcgen takes fixed-base serial chains of "
                         "revolute, continuous and prismatic joints")
        if j.type not in (*_MOVING, "fixed"):
            raise u.fail(where, f"unknown joint type '{j.type}'")
        origin = _origin(j.origin, where, file)
        if j in moving:
            if getattr(j, "mimic", None) is not None:
                raise u.fail(where, "is a mimic joint: its motion depends on another joint, "
                             "which a serial chain model cannot express")
            tree.chain.append((j, T @ origin_placement(origin), origin if plain else None))
            body = _Body([j.child])
            inert = _inertial(u.links[j.child], file)
            if inert:
                body.add(*inert)
            tree.bodies.append(body)
            _walk(u, tree, on_chain, j.child, len(tree.bodies) - 1, Placement.identity(), True)
        else:
            if j.type != "fixed":
                tree.locked.append(j.name)
            T2 = T @ origin_placement(origin)
            tree.frames.append((j.child, carrier, T2))
            tree.merged.append(j.child)
            inert = _inertial(u.links[j.child], file)
            if inert and carrier >= 0:
                m, c, Ic = inert
                R = sp.Matrix(T2.R_exact)
                tree.bodies[carrier].add(m, R * c + sp.Matrix(T2.p_exact), R * Ic * R.T)
                tree.bodies[carrier].links.append(j.child)
            _walk(u, tree, on_chain, j.child, carrier, T2, False)


def _write_joints(doc: ModelWriter, u: _Urdf, chain: list[tuple], joint_names: list[str],
                  label: str, limits_given: tuple[float | None, float | None]
                  ) -> tuple[list[str], list[str]]:
    """The [[joints]] entries and their drives; (joints whose limits the options supplied,
    angles a rounding away from a right angle)."""
    file = u.file
    supplied: list[str] = []
    near: list[str] = []
    for k, (j, pl, verbatim) in enumerate(chain):
        where = f"URDF {label}: joint '{j.name}'"
        axis = [_exact(v, f"joint '{j.name}' <axis>", file) for v in (j.axis or [1.0, 0.0, 0.0])]
        norm = math.sqrt(sum(float(a) ** 2 for a in axis))
        if abs(norm - 1.0) > AXIS_TOLERANCE:
            raise u.fail(f"joint '{j.name}' <axis>", f"must be a unit vector, its norm is {norm:g}")
        limits = _limits(u, j, limits_given)
        if verbatim is not None:  # angles a rounding away from a right angle (rpy="1.5708")
            for v in verbatim.rpy:
                off = abs(to_float(v) - round(to_float(v) / (math.pi / 2)) * math.pi / 2)
                if 0 < off < NEAR_RIGHT_ANGLE:
                    near.append(f"{j.name} ({to_float(v):g}, {off:.2g} rad off)")
        limit_source = where + " <limit>"
        if limits[4]:
            supplied.append(j.name)
            limit_source += ", with the drive limits it lacks given to smcgen import"
        folded = "" if verbatim is not None else " (with the fixed joints before it composed in)"
        fields: dict = {"name": joint_names[k], "type": j.type,
                        "origin": _origin_fields(pl, verbatim), "axis": [float(a) for a in axis]}
        if j.type != "continuous":
            fields["position_limits"] = list(limits[:2])
        fields["velocity_limit"] = limits[3]
        fields[kind_of_urdf(j.type).effort_field] = limits[2]
        doc.append("joints", fields)
        doc.set_drive(k, 0.0, _dyn(j, "damping", file), _dyn(j, "friction", file), {
            "geometry": where + " <origin> and <axis>" + folded, "limits": limit_source,
            "armature": "not in URDF: 0 (set the reflected rotor inertia)",
            "friction": where + " <dynamics damping friction> (0 when absent)"})
    return supplied, near


def _write_links(doc: ModelWriter, u: _Urdf, bodies: list[_Body], chain: list[tuple],
                 link_names: list[str], label: str) -> list[str]:
    """The [[links]] entries, one body per moving joint; the links kept as the URDF has them
    though their inertia is not physical."""
    nonphysical: list[str] = []
    for k, body in enumerate(bodies):
        link = chain[k][0].child
        if not body.mass > 0:
            raise u.fail(f"link '{link}'", "has no mass (no <inertial>, and no link fixed to it "
                         "has one): every moving body of the chain needs one")
        com, inertia = body.com_and_inertia()
        folded = body.links[1:]
        src = f"URDF {label}: link '{link}' <inertial>" + (
            f", with the links fixed to it folded in: {', '.join(folded)}" if folded else "")
        numeric = [[to_float(inertia[r, c]) for c in range(3)] for r in range(3)]
        waiver = None
        if violates_triangle(np.array(numeric)):
            waiver = "as in the URDF: its principal moments violate the triangle inequality"
            nonphysical.append(link_names[k])
        doc.append("links", {"name": link_names[k]})
        doc.set_body(k, to_float(body.mass), [to_float(v) for v in com], numeric,
                     {"mass": src, "com": src, "inertia": src}, nonphysical=waiver)
    return nonphysical


def _write_frames(doc: ModelWriter, frames: list[tuple[str, int, Placement]],
                  frame_names: list[str], link_names: list[str], tool_index: int | None,
                  label: str) -> None:
    """The [[frames]] entries: the fixed links, on the body each hangs on; one the tool."""
    for k, (link, carrier, pl) in enumerate(frames):
        parent = link_names[carrier] if carrier >= 0 else "base"
        fields = {"name": frame_names[k], "parent": parent, "origin": _origin_fields(pl, None)}
        if k == tool_index:
            fields["tool"] = True
        fields["source"] = {"geometry": f"URDF {label}: link '{link}', fixed below '{parent}'"}
        doc.append("frames", fields)


def _moves_below(u: _Urdf, joint: object) -> bool:
    """Whether the joint or one below it moves (a loop, not recursion: a chain of hundreds of
    fixed links is legal URDF)."""
    stack = [joint]
    while stack:
        j = stack.pop()
        if j.type in _MOVING:  # type: ignore[attr-defined]
            return True
        stack.extend(u.children[j.child])  # type: ignore[attr-defined]
    return False


def _tool(frames: list, frame_names: list[str], link_names: list[str], chain: list,
          tip: str | None) -> int | None:
    """Index of the tool frame among the extra frames, None for the last link: the --tip link,
    else the frame furthest down the last body's fixed subtree (tool0, flange, hand)."""
    last = len(chain) - 1
    if tip is not None:
        for k, (link, _, _) in enumerate(frames):
            if link == tip:
                return k
        return None
    best, depth = None, 0.0
    for k, (_, carrier, pl) in enumerate(frames):
        if carrier == last:
            d = float(sum(to_float(v) ** 2 for v in pl.p_exact))
            if best is None or d >= depth:
                best, depth = k, d
    return best


def _limits(u: _Urdf, j: object,
            given: tuple[float | None, float | None]) -> tuple[float, float, float, float, bool]:
    """(lower, upper, effort, velocity, whether a drive limit came from `given`): a URDF may
    leave <limit> out of a continuous joint, and ROS-Industrial writes effort="0"; then the
    limits given to the import (--effort, --velocity) stand in, or the joint is refused."""
    where = f"joint '{j.name}' <limit>"  # type: ignore[attr-defined]
    lim = getattr(j, "limit", None)
    if lim is None and j.type != "continuous":  # type: ignore[attr-defined]
        raise u.fail(where, "missing: a revolute or prismatic joint needs its position limits")
    vals = []
    for key in ("lower", "upper", "effort", "velocity"):
        v = getattr(lim, key, None) if lim is not None else None
        v = 0.0 if v is None else v
        vals.append(float(_exact(v, f"{where} {key}", u.file)))
    lower, upper, effort, velocity = vals
    supplied = False
    for i, (key, option) in enumerate((("effort", "--effort"), ("velocity", "--velocity"))):
        if not vals[2 + i] > 0:
            if given[i] is None:
                have = "absent" if lim is None else f"{vals[2 + i]:g}"
                raise u.fail(f"{where} {key}", f"{have}: smcgen needs the drive's {key} limit; "
                             f"give it with {option}")
            vals[2 + i], supplied = float(given[i]), True
    lower, upper, effort, velocity = vals
    if j.type != "continuous" and not lower < upper:  # type: ignore[attr-defined]
        raise u.fail(where, f"lower {lower:g} must be below upper {upper:g}")
    return lower, upper, effort, velocity, supplied


def _dyn(j: object, key: str, file: str) -> float:
    d = getattr(j, "dynamics", None)
    v = getattr(d, key, None) if d is not None else None
    value = float(_exact(0.0 if v is None else v,
                         f"joint '{j.name}' <dynamics {key}>", file))  # type: ignore[attr-defined]
    if value < 0:
        raise ModelError(file, f"joint '{j.name}' <dynamics {key}>",  # type: ignore[attr-defined]
                         f"must not be negative, got {value:g}")
    return value


def _gravity(u: _Urdf, base: str) -> list[float]:
    T = Placement.identity()
    for j in u.path(u.root, base):
        T = T @ origin_placement(_origin(j.origin, f"joint '{j.name}'", u.file))
    g = sp.Matrix(T.R_exact).T * sp.Matrix([0, 0, sp.Rational("-9.81")])
    return [to_float(v) for v in g]


def _title(text: str) -> str:
    clean = re.sub(r"[^A-Za-z0-9 ,.:;()'+&_-]", " ", text).strip() or "robot"
    return f"{clean[:60]} (imported from URDF)"


def _validate(text: str, file: str, name: str) -> None:
    """The output must load: a check of the importer itself, before anything is written."""
    try:
        ModelWriter.read_back(text, f"{name}.toml")
    except ModelError as exc:
        raise ModelError(file, exc.field, f"{exc.reason} (in the imported model)") from None


def write_model(imported: ImportedModel, out: Path, force: bool = False) -> None:
    """Write beside the target and rename over it: never half a file, never a file of the
    user's replaced unless `force`."""
    if out.exists() and not force:
        raise ModelError(str(out), "(output)", "exists: pass --force to replace it")
    if out.exists() and not out.is_file():
        raise ModelError(str(out), "(output)", "is not a regular file")
    replace_file(out, imported.text)
