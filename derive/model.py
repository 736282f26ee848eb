"""The robot model file's schema: TOML in, a validated, immutable `RobotModel` out.

The types are in derive/robot.py, the typed TOML access in derive/tables.py; this module knows
the file's fields, their units and sources, and what makes a model physical.

Every failure is a `ModelError` naming the file, the field path (`links[2].inertia`) and the
reason. Unknown keys are errors too: a typo must not silently fall back to a default.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp

from smcgen import contract
from smcgen import laws as laws_registry

from .errors import ModelError
from .expr import ExprError, parse_value
from .joints import EFFORT_FIELDS, MOVING_URDF_TYPES, kind_of_urdf
from .names import is_identifier, robot_name_problem, title_problem
from .robot import ControllerDefaults, Frame, Joint, Link, RobotModel
from .tables import (
    ANGLE_SCALE,
    MAX_SNAP_TOLERANCE,
    SNAP_TOLERANCE,
    TableReader,
    float_range_problem,
    read_regular_file,
    read_toml,
    to_rad,
)

FORMAT_VERSION = 1
_LENGTH_SCALE = {"m": sp.Integer(1), "mm": sp.Rational(1, 1000)}
ESTIMATORS = tuple(contract.ESTIMATORS)
DEFAULT_FAULT_TIMEOUT = "0.02"  # s of refused samples in a row before the controller faults out


JOINT_TYPES = MOVING_URDF_TYPES
DH_FIELDS = ("alpha", "a", "d", "theta_offset")


def _sources(r: TableReader, keys: Sequence[str]) -> None:
    """Every number's provenance must be stated: the file says where each value comes from."""
    src = r.sub("source")
    for key in keys:
        text = src.text(key)
        if not text.strip():
            src.fail(key, "must say where the value comes from ('estimate' is honest)")
    src.done()


def _check_inertia(r: TableReader, inertia: np.ndarray, waived: bool) -> None:
    if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12 * max(1.0, np.abs(inertia).max())):
        raise r.fail("inertia", "not symmetric")
    eig = np.linalg.eigvalsh(inertia)
    if not eig[0] > 0:
        raise r.fail("inertia", f"not positive definite (smallest eigenvalue {eig[0]:g})")
    if not waived and violates_triangle(inertia):
        raise r.fail("inertia", "principal moments violate the triangle inequality "
                     f"({eig[0]:g}, {eig[1]:g}, {eig[2]:g}); a published set that does may "
                     "say so in 'nonphysical_inertia'")


def violates_triangle(inertia: np.ndarray) -> bool:
    """A principal moment above the sum of the other two (beyond rounding): no rigid body."""
    eig = np.linalg.eigvalsh(inertia)
    tol = 1e-12 * eig.sum()
    return any(eig[i] > eig[(i + 1) % 3] + eig[(i + 2) % 3] + tol for i in range(3))


def _finite(r: TableReader, key: str, value: float) -> float:
    if not math.isfinite(value):
        raise r.fail(key, "must be finite")
    return value


# The most joints a model may have: the largest chain `smcgen scaling` measures (all kernels
# 732 KiB of C and about 21 s of serial compile at 20 joints, docs/benchmarks.md).
MAX_JOINTS = 20


def _size_estimate(n: int) -> str:
    """Rough size of all generated kernels for n joints, from the measured growth (C size as
    DOF^1.2 from 3 to 20 joints)."""
    return f"about {732 * (n / 20) ** 1.2 / 1024:.1f} MB of C for {n}"


def load_model(path: str | Path, data: bytes | None = None) -> RobotModel:
    """Parse and validate a model file (or `data`, the text a writer is about to put at
    `path`, so what it refuses is named as that file). Raises `ModelError` on any defect."""
    file = str(path)
    data = read_regular_file(file) if data is None else data
    doc = read_toml(file, data)
    if isinstance(doc.get("robot"), str) and "exercise" in doc:
        raise ModelError(file, "(file)", "a scenario file, not a model file: pass the model "
                         f"file of robot '{doc['robot']}' (its scenario is found beside it)")
    top = TableReader(file, doc, "")

    fmt = top.raw("format")
    if fmt != FORMAT_VERSION:
        raise top.fail("format", f"unsupported format {fmt!r} (this smcgen reads {FORMAT_VERSION})")

    base: dict[str, sp.Expr] = {"pi": sp.pi}  # what every number may name
    name, title, convention, angle_unit, length, snap, gravity = _robot(top, base)
    names, constants = _constants(top, base)

    joints: list[Joint] = []
    joint_tables = top.items("joints")
    snapped: list[str] = []
    if len(joint_tables) > MAX_JOINTS:
        raise top.fail("joints", f"{len(joint_tables)} joints: at most {MAX_JOINTS} are "
                       f"supported (the largest chain measured: 732 KiB of C and about 21 s of "
                       f"compile at 20 joints; {_size_estimate(len(joint_tables))})")
    for i, jr in enumerate(joint_tables):
        joints.append(_joint(jr, names, angle_unit, length, convention, snapped,
                             f"joints[{i}]"))

    links: list[Link] = []
    for lr in top.items("links"):
        links.append(_link(lr, names, length))
        lr.done()

    if len(links) != len(joints):
        raise top.fail("links", f"{len(links)} links for {len(joints)} joints (one link per joint)")
    _check_names(file, joints, links)

    frames = _frames(top, names, angle_unit, length, snapped, links) if top.has("frames") else ()
    controller = _controller(top.sub("controller"), names, len(joints)) \
        if top.has("controller") else None
    top.done()

    return RobotModel(
        path=file,
        sha256=hashlib.sha256(data).hexdigest(),
        name=name,
        title=title,
        convention=convention,
        gravity=gravity,
        constants=constants,
        joints=tuple(joints),
        links=tuple(links),
        controller=controller,
        snapped=tuple(snapped),
        snap_tolerance=snap,
        frames=frames,
    )


def _robot(top: TableReader, base: Mapping[str, sp.Expr]
           ) -> tuple[str, str, str, str, sp.Expr, float, np.ndarray]:
    """[robot]: name, title, DH convention ("" without), angle unit, the length unit's scale,
    the snap tolerance (also set on `top`, for the angles read after it) and gravity."""
    robot = top.sub("robot")
    name = robot.text("name")
    problem = robot_name_problem(name)
    if problem:
        raise robot.fail("name", problem)
    title = robot.text("title")
    problem = title_problem(title)
    if problem:
        raise robot.fail("title", problem)
    convention = (robot.text("dh_convention", ("modified", "standard"))
                  if robot.has("dh_convention") else "")
    angle_unit = robot.text("angle_unit", tuple(ANGLE_SCALE))
    length = _LENGTH_SCALE[robot.text("length_unit", tuple(_LENGTH_SCALE))]
    snap = robot.real("snap_tolerance", base, default=repr(SNAP_TOLERANCE), nonneg=True)
    if snap > MAX_SNAP_TOLERANCE:
        raise robot.fail("snap_tolerance", f"at most {MAX_SNAP_TOLERANCE:g} rad, got {snap:g}")
    top.snap_tolerance = snap
    gravity = np.array([float(g) for g in robot.vector("gravity", base, 3)])
    if not np.all(np.isfinite(gravity)):
        raise robot.fail("gravity", "must be finite")
    robot.text("gravity_source")
    robot.done()
    return name, title, convention, angle_unit, length, snap, gravity


def _constants(top: TableReader, base: Mapping[str, sp.Expr]
               ) -> tuple[dict[str, sp.Expr], dict[str, float]]:
    """[constants]: the names every later number may use (exact), and their values."""
    names = dict(base)
    constants: dict[str, float] = {}
    if top.has("constants"):
        consts = top.sub("constants")
        for key in consts.table:
            if not is_identifier(key) or key == "pi":
                raise consts.fail(key, "constant names are lowercase identifiers other than 'pi'")
            c = consts.sub(key)
            names[key] = c.exact("value", names)
            constants[key] = float(names[key])
            c.text("source")
            c.done()
            consts.used.add(key)
        consts.done()
    return names, constants


def _link(lr: TableReader, names: Mapping[str, sp.Expr], length: sp.Expr) -> Link:
    """One [[links]] entry: a body of positive mass whose inertia is physical (or waived)."""
    file = lr.file
    mass = lr.exact("mass", names)
    if not float(mass) > 0:
        raise lr.fail("mass", f"must be positive, got {float(mass):g}")
    com = sp.ImmutableMatrix([v * length for v in lr.vector("com", names, 3)])
    rows = lr.raw("inertia")
    if not isinstance(rows, list) or len(rows) != 3:
        raise lr.fail("inertia", "expected a 3x3 array (three rows of three)")
    inertia = [[sp.Integer(0)] * 3 for _ in range(3)]
    for i, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != 3:
            raise ModelError(file, f"{lr.field('inertia')}[{i}]", "expected a row of 3 values")
        for j, v in enumerate(row):
            try:
                inertia[i][j] = parse_value(v, names) * length**2
            except ExprError as exc:
                raise ModelError(file, f"{lr.field('inertia')}[{i}][{j}]", str(exc)) from None
            problem = float_range_problem(float(inertia[i][j]))
            if problem:
                raise ModelError(file, f"{lr.field('inertia')}[{i}][{j}]", problem)
    link = Link(name=lr.text("name"), mass_exact=mass, com_exact=com,
                inertia_exact=sp.ImmutableMatrix(inertia))
    waiver = lr.text("nonphysical_inertia", default="")
    _check_inertia(lr, link.inertia, waived=bool(waiver.strip()))
    _sources(lr, ("mass", "com", "inertia"))
    _finite(lr, "mass", link.mass)
    return link


def _check_names(file: str, joints: list[Joint], links: list[Link]) -> None:
    """Joint and link names: lowercase identifiers, each once in its kind."""
    for kind, items in (("joints", joints), ("links", links)):
        seen: set[str] = set()
        for i, item in enumerate(items):
            if not is_identifier(item.name):
                raise ModelError(file, f"{kind}[{i}].name", "must be a lowercase identifier")
            if item.name in seen:
                raise ModelError(file, f"{kind}[{i}].name", f"duplicate name '{item.name}'")
            seen.add(item.name)


def _joint(jr: TableReader, names: Mapping[str, sp.Expr], angle_unit: str, length: sp.Expr,
           convention: str, snapped: list[str], where: str) -> Joint:
    jtype = jr.text("type", JOINT_TYPES)
    kind = kind_of_urdf(jtype)
    zero = sp.Integer(0)
    origin, axis = None, (zero, zero, sp.Integer(1))
    if jr.has("origin") or jr.has("axis"):
        for key in DH_FIELDS:
            if jr.has(key):
                raise jr.fail(key, "a DH field in a joint placed by origin and axis: "
                              "write one or the other")
        origin = jr.origin("origin", names, angle_unit, length, snapped)
        axis = jr.axis("axis", names)
        alpha = a = d = offset = zero
    else:
        if not convention:
            raise ModelError(jr.file, "robot.dh_convention",
                             f"missing: {where} is a DH row (alpha, a, d, theta_offset); "
                             "say which convention, or place the joint by origin and axis")
        alpha = jr.angle("alpha", names, angle_unit, snapped)
        a = jr.length("a", names, length)
        d = jr.length("d", names, length)
        offset = jr.angle("theta_offset", names, angle_unit, snapped)
    if jtype == "continuous":
        if jr.has("position_limits"):
            raise jr.fail("position_limits", "a continuous joint has no position limits "
                          "(make it revolute to give some)")
        q_min, q_max = -math.pi, math.pi  # the range checks sample from
    else:
        lim = jr.vector("position_limits", names, 2)
        q_min, q_max = (float(v * length) if kind.linear
                        else float(to_rad(jr, f"position_limits[{i}]", v, angle_unit))
                        for i, v in enumerate(lim))
        if not q_min < q_max:
            raise jr.fail("position_limits", f"min {q_min:g} must be below max {q_max:g}")
    effort = kind.effort_field
    for wrong in EFFORT_FIELDS:
        if wrong != effort and jr.has(wrong):
            raise jr.fail(wrong, f"a {jtype} joint's drive limit is '{effort}'")
    fr = jr.sub("friction")
    joint = Joint(
        name=jr.text("name"), alpha=alpha, a=a, d=d, theta_offset=offset,
        q_min=q_min, q_max=q_max,
        qd_max=jr.real("velocity_limit", names, positive=True),
        tau_max=jr.real(effort, names, positive=True),
        armature=jr.real("armature", names, nonneg=True),
        viscous=fr.real("viscous", names, nonneg=True),
        coulomb=fr.real("coulomb", names, nonneg=True),
        kind=kind.name, continuous=jtype == "continuous",
        origin=origin, axis=axis,
    )
    fr.done()
    _sources(jr, ("geometry", "limits", "armature", "friction"))
    jr.done()
    return joint


def _frames(top: TableReader, names: Mapping[str, sp.Expr], angle_unit: str, length: sp.Expr,
            snapped: list[str], links: Sequence[Link]) -> tuple[Frame, ...]:
    link_index = {lk.name: i for i, lk in enumerate(links)}
    frames: list[Frame] = []
    taken = set(link_index)
    for fr in top.items("frames"):
        name = fr.text("name")
        if not is_identifier(name):
            raise fr.fail("name", "must be a lowercase identifier")
        if name in taken:
            raise fr.fail("name", f"'{name}' already names a link or a frame")
        taken.add(name)
        parent = fr.text("parent")
        if parent != "base" and parent not in link_index:
            raise fr.fail("parent", f"'{parent}' is no link of the model (nor 'base')")
        tool = fr.raw("tool", False)
        if not isinstance(tool, bool):
            raise fr.fail("tool", "expected true or false")
        if tool and any(f.tool for f in frames):
            raise fr.fail("tool", "only one frame can be the tool frame")
        frames.append(Frame(name=name, parent=link_index.get(parent, -1),
                            origin=fr.origin("origin", names, angle_unit, length, snapped),
                            tool=tool))
        _sources(fr, ("geometry",))
        fr.done()
    return tuple(frames)


def _controller(cr: TableReader, names: Mapping[str, sp.Expr], n: int) -> ControllerDefaults:
    sample_time = _estimator_gain(cr, "sample_time", contract.SAMPLE_TIME, names)
    timeout = cr.real("fault_timeout", names, default=DEFAULT_FAULT_TIMEOUT, positive=True)
    if timeout > 10.0 or timeout < sample_time:
        raise cr.fail("fault_timeout", f"must lie between sample_time and 10 s, got {timeout:g}")
    law_names = cr.raw("laws", default=list(laws_registry.DEFAULT_LAWS))
    if not isinstance(law_names, list) or not all(isinstance(x, str) for x in law_names):
        raise cr.fail("laws", "expected an array of law names")
    try:
        laws = laws_registry.law_set(law_names)
    except laws_registry.LawError as exc:
        raise cr.fail("laws", str(exc)) from None
    tables = {law.table: cr.sub(law.table) if law.table and cr.has(law.table) else None
              for law in laws}
    gains: dict[str, Any] = {}
    for gain in laws_registry.gains_of_set(laws):
        owner = next((law for law in laws if gain in law.gains), None)
        reader = tables.get(owner.table) if owner and owner.table else cr
        gains[gain.name] = _gain(reader, gain, names, n) if reader else gain.default_value(n)
    for reader in tables.values():
        if reader is not None:
            reader.text("source", default="")
            reader.done()
    for key in cr.table:
        if isinstance(cr.table[key], Mapping) and key not in tables:
            raise cr.fail(key, f"gains of a law not in laws ({', '.join(law_names)})")
    controller = ControllerDefaults(
        sample_time=sample_time,
        estimator=cr.text("estimator", ESTIMATORS),
        lowpass_cutoff_hz=_estimator_gain(cr, "lowpass_cutoff_hz", contract.LOWPASS_HZ,
                                          names),
        lowpass_damping=_estimator_gain(cr, "lowpass_damping", contract.LOWPASS_ZETA,
                                        names),
        max_missed=round(timeout / sample_time),
        laws=tuple(law_names),
        gains=gains,
    )
    if controller.lowpass_cutoff_hz >= 0.5 / controller.sample_time:
        raise cr.fail("lowpass_cutoff_hz", "must be below the Nyquist frequency 1/(2 sample_time)")
    cr.text("source")
    for key in sorted(set(cr.table) - cr.used):
        owners = [law.name for law in laws_registry.registry().values()
                  if any(g.name == key for g in law.gains) and law.table is None]
        if owners:
            raise cr.fail(key, f"a gain of {' and '.join(owners)}, which laws does not list "
                          f"({', '.join(law_names)})")
    cr.done()
    return controller


def with_law_set(model: RobotModel, laws: Sequence[str]) -> RobotModel:
    """`model` with a controller of another law set drawn from its own (what a firmware with
    fewer laws holds), the gains of the laws it drops left out; for sizes and comparisons,
    in memory (the model file is unchanged, so is its sha256)."""
    from dataclasses import replace

    c = model.controller
    if c is None or not set(laws) <= set(c.laws):
        raise ModelError(model.path, "controller.laws", f"{', '.join(laws)} is not a subset of "
                         f"{', '.join(c.laws) if c else 'no controller'}")
    keep = {g.name for g in laws_registry.gains_of_set(laws_registry.law_set(laws))}
    return replace(model, controller=replace(c, laws=tuple(laws), gains={
        k: v for k, v in c.gains.items() if k in keep}))


def _estimator_gain(r: TableReader, key: str, gain: contract.Gain,
                    names: Mapping[str, sp.Expr]) -> float:
    """One of the estimator's gains under its model-file key, within the controller's range."""
    value = r.real(key, names)
    problem = gain.problem(value)
    if problem:
        raise r.fail(key, problem)
    return value


def _gain(r: TableReader, gain: contract.Gain, names: Mapping[str, sp.Expr], n: int) -> Any:
    """One law gain from its table: per joint a value or an array of n; the law's range."""
    if not r.has(gain.name):
        if gain.default is None:
            raise r.fail(gain.name, "missing required field")
        r.used.add(gain.name)
        return gain.default_value(n)
    if gain.per_joint:
        values = r.per_joint(gain.name, names, n, positive=False)
    else:
        values = np.array([r.real(gain.name, names)])
    for v in values:
        problem = gain.problem(float(v))
        if problem:
            raise r.fail(gain.name, problem)
    return values if gain.per_joint else float(values[0])
