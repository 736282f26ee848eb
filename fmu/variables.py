"""The controller FMU's variables, from the generated layout and the laws' gain declarations.

Every variable is one scalar of the controller's contract: an input the step reads (measured
positions and velocities, the reference), an output it writes (torques, its status, the law
that ran), or a parameter (each element of the gains struct, and whether velocities are
measured). Value references are unique across types and stable for a law set: inputs, outputs,
then the gains in the struct's order, each per-joint gain joint by joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from smcgen.derive.robot import RobotModel
from smcgen.laws import APPROACH, BLEND_TIME, ESTIMATOR_GAINS, Gain, gains_of_set, law_set

if TYPE_CHECKING:
    from smcgen.simulate.world import World

# The reference struct's fields and what they are, as the FMU names them.
REFERENCE = (("q_d", "q", "desired position", "rad"), ("qd_d", "qd", "desired velocity", "rad/s"),
             ("qdd_d", "qdd", "desired acceleration", "rad/s2"),
             ("qddd_d", "qddd", "desired jerk", "rad/s3"))


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    kind: str  # "Real", "Integer" or "Boolean"
    causality: str  # "input", "output" or "parameter"
    variability: str  # "continuous", "discrete", "fixed" or "tunable"
    description: str
    slot: str  # the wrapper's C lvalue of the group's first element
    index: int = 0  # element within the group
    unit: str | None = None
    start: float | int | bool | None = None
    min: float | None = None  # only closed ends: FMI's min and max are inclusive
    max: float | None = None


@dataclass(frozen=True)
class Group:
    """Consecutive value references that the wrapper maps to one C array (or scalar)."""

    first: int
    count: int
    kind: str
    slot: str
    role: str  # "input", "output", "gain" (applied through set_gains) or "fixed"


def _unit(text: str, prismatic: bool) -> str:
    """A gain's unit for one joint: "rad/s (m/s prismatic)" is rad/s or m/s."""
    if " (" in text and text.endswith(" prismatic)"):
        rotary, linear = text[:-len(" prismatic)")].split(" (", 1)
        return linear if prismatic else rotary
    return text


def _fmi_unit(text: str) -> str:
    """FMI unit names are free strings; written without spaces, as Modelica spells them."""
    return text.replace(" ", ".") if text else "1"


def _bounds(g: Gain) -> tuple[float | None, float | None, str]:
    lo = g.low if g.low_closed and math.isfinite(g.low) else None
    hi = g.high if g.high_closed and math.isfinite(g.high) else None
    return lo, hi, g.interval()


def controller_variables(model: RobotModel, defaults: dict[str, list[float] | float | int],
                         measured_velocity: bool) -> tuple[list[Variable], list[Group]]:
    """The variables and their value-reference groups. `defaults` holds each gains field's
    default as the C's default_gains writes it (a list per joint)."""
    assert model.controller is not None
    n, joints = model.n, model.joints
    names = [j.name for j in joints]
    prismatic = [j.motion.effort_unit == "N" for j in joints]
    out: list[Variable] = []
    groups: list[Group] = []

    def group(kind: str, slot: str, role: str, rows: list[Variable]) -> None:
        groups.append(Group(rows[0].vr, len(rows), kind, slot, role))
        out.extend(rows)

    def joint_rows(prefix: str, kind: str, causality: str, variability: str, doc: str,
                   slot: str, units: list[str], start: list | None = None,
                   lo: float | None = None, hi: float | None = None) -> list[Variable]:
        first = len(out)
        return [Variable(f"{prefix}.{names[j]}", first + j, kind, causality, variability,
                         f"{doc}, joint {names[j]}", slot, j, units[j],
                         None if start is None else start[j], lo, hi) for j in range(n)]

    lin = ["m" if p else "rad" for p in prismatic]
    rate = [u + "/s" for u in lin]
    effort = ["N" if p else "N.m" for p in prismatic]
    group("Real", "d->q", "input", joint_rows("q", "Real", "input", "continuous",
                                              "measured position", "d->q", lin, [0.0] * n))
    group("Real", "d->qd", "input", joint_rows(
        "qd", "Real", "input", "continuous", "measured velocity (read only when "
        "measured_velocity is true)", "d->qd", rate, [0.0] * n))
    for name, field, doc, unit in REFERENCE:
        units = [unit.replace("rad", "m") if p else unit for p in prismatic]
        group("Real", f"d->ref.{field}", "input", joint_rows(
            name, "Real", "input", "continuous", doc, f"d->ref.{field}", units, [0.0] * n))
    group("Real", "d->tau", "output", joint_rows("tau", "Real", "output", "discrete",
                                                  "torque to apply (force for a prismatic "
                                                  "joint), held until the next step",
                                                  "d->tau", effort))
    first = len(out)
    group("Integer", "&d->status", "output", [Variable(
        "status", first, "Integer", "output", "discrete", "the step's status: >= 0 a torque was "
        "computed (1: saturated), < 0 refused (the model description's Status type)",
        "&d->status")])
    group("Integer", "&d->law_running", "output", [Variable(
        "law_running", first + 1, "Integer", "output", "discrete", "the law the last step ran",
        "&d->law_running")])
    group("Boolean", "&d->measured_velocity", "fixed", [Variable(
        "measured_velocity", first + 2, "Boolean", "parameter", "fixed", "true: the step reads "
        "the qd inputs; false: it estimates velocity from q (the TDE is matched to the "
        "choice)", "&d->measured_velocity", start=measured_velocity)])

    declared = {g.name: g for g in gains_of_set(law_set(model.controller.laws))}
    declared |= {g.name: g for g in (BLEND_TIME, *APPROACH, *ESTIMATOR_GAINS)}
    tau_max = Gain("tau_max", "N m (N prismatic)", "torque limit, at most the model's drive "
                   "limit")
    for field, value in defaults.items():
        slot = f"d->pending.{field}"
        if field in ("law", "estimator", "max_missed"):
            doc = {"law": "the law to run (the model description's Law type); may change at "
                          "any step",
                   "estimator": "0: backward differences, 1: second-order low-pass",
                   "max_missed": "refused samples in a row before ERR_TIMEOUT"}[field]
            group("Integer", f"&{slot}", "gain", [Variable(
                field, len(out), "Integer", "parameter", "tunable", doc, f"&{slot}",
                start=int(value), min=0.0 if field != "law" else None)])
            continue
        g = tau_max if field == "tau_max" else declared[field]
        lo, hi, interval = _bounds(g)
        if field == "tau_max":
            hi = None
        fixed = field == "td"  # the FMU's communication step
        variability = "fixed" if fixed else "tunable"
        role = "fixed" if fixed else "gain"
        doc = f"{g.doc}, {interval}" if field != "tau_max" else \
            "torque limit, (0, the model's drive limit]"
        if isinstance(value, list):
            units = [_fmi_unit(_unit(g.unit, p)) for p in prismatic]
            group("Real", slot, role, joint_rows(field, "Real", "parameter", variability, doc,
                                                 slot, units, value, lo, hi))
        else:
            slot = f"&{slot}"
            group("Real", slot, role, [Variable(field, len(out), "Real", "parameter",
                                                variability, doc, slot, 0,
                                                _fmi_unit(_unit(g.unit, False)), value,
                                                lo, hi)])
    return out, groups


_THETA_UNITS = {"m": "kg", "hx": "kg.m", "hy": "kg.m", "hz": "kg.m", "armature": "kg.m2"}


def plant_variables(model: RobotModel, world: World, start: list[float], td: float
                    ) -> tuple[list[Variable], list[Group]]:
    """The plant FMU's variables: torques and encoder noise in; true positions and velocities,
    the encoder's reading and counts out; the world (bodies, friction, disturbance, encoder,
    drives where it has them, integration) as fixed parameters, their starts the scenario's."""
    from smcgen.derive.plant import PARAMETER_NAMES

    n, names = model.n, [j.name for j in model.joints]
    prismatic = [j.motion.effort_unit == "N" for j in model.joints]
    lin = ["m" if p else "rad" for p in prismatic]
    out: list[Variable] = []
    groups: list[Group] = []

    def add(kind: str, slot: str, role: str, causality: str, variability: str,
            rows: list[tuple[str, str, str | None, float | int | None]],
            lo: float | None = None) -> None:
        first = len(out)
        groups.append(Group(first, len(rows), kind, slot, role))
        out.extend(Variable(name, first + k, kind, causality, variability, doc, slot, k, unit,
                            start, lo) for k, (name, doc, unit, start) in enumerate(rows))

    def per_joint(prefix: str, doc: str, units: list[str | None], values=None):
        return [(f"{prefix}.{names[j]}", f"{doc}, joint {names[j]}", units[j],
                 None if values is None else float(values[j])) for j in range(n)]

    effort = ["N" if p else "N.m" for p in prismatic]
    add("Real", "d->tau", "input", "input", "continuous",
        per_joint("tau", "torque applied (force for a prismatic joint), held over the step",
                  effort, [0.0] * n))
    add("Real", "d->z", "input", "input", "continuous",
        per_joint("z", "this sample's standard-normal encoder noise draw (0: none)",
                  ["1"] * n, [0.0] * n))
    add("Real", "d->x", "output", "output", "discrete",
        per_joint("q", "true position", lin))
    add("Real", "(d->x + N)", "output", "output", "discrete",
        per_joint("qd", "true velocity", [u + "/s" for u in lin]))
    add("Real", "d->q_meas", "output", "output", "discrete",
        per_joint("q_meas", "the encoder's reading: position in whole counts", lin))
    add("Integer", "d->counts", "output", "output", "discrete",
        per_joint("counts", "the encoder's reading in counts", [None] * n))
    add("Real", "d->q_start", "fixed", "parameter", "fixed",
        per_joint("q_start", "position at rest when initialisation ends", lin, start))
    theta = world.theta.reshape(n, len(PARAMETER_NAMES))
    add("Real", "d->theta", "fixed", "parameter", "fixed",
        [(f"theta.{names[j]}.{p}", f"true body parameter {p} of joint {names[j]}'s frame "
          "(derive/plant.py: mass, first moments, inertia about the joint frame, armature)",
          _THETA_UNITS.get(p, "kg.m2"), float(theta[j, k]))
         for j in range(n) for k, p in enumerate(PARAMETER_NAMES)])
    add("Real", "d->viscous", "fixed", "parameter", "fixed",
        per_joint("viscous", "true viscous friction", ["N.s/m" if p else "N.m.s/rad"
                                                       for p in prismatic], world.viscous))
    add("Real", "d->coulomb", "fixed", "parameter", "fixed",
        per_joint("coulomb", "true Coulomb friction, smoothed by tanh(v / coulomb_smoothing)",
                  effort, world.coulomb))
    add("Real", "&d->smoothing", "fixed", "parameter", "fixed",
        [("coulomb_smoothing", "velocity width of the Coulomb friction's tanh", "rad/s",
          float(world.coulomb_smoothing))])
    add("Real", "d->dis_amp", "fixed", "parameter", "fixed",
        per_joint("disturbance.amplitude", "amplitude of the wearer's disturbance torque",
                  effort, world.dis_amp))
    terms = int(world.dis_frequency.size)
    if terms:
        add("Real", "d->dis_freq", "fixed", "parameter", "fixed",
            [(f"disturbance.frequency[{k + 1}]", "frequency of the disturbance's term", "Hz",
              float(world.dis_frequency[k])) for k in range(terms)])
        add("Real", "d->dis_weight", "fixed", "parameter", "fixed",
            [(f"disturbance.weight[{k + 1}]", "weight of the disturbance's term", "1",
              float(world.dis_weight[k])) for k in range(terms)])
        add("Real", "d->dis_phase", "fixed", "parameter", "fixed",
            [(f"disturbance.phase[{k + 1}].{names[j]}", "phase of the disturbance's term",
              "rad", float(world.dis_phase[k, j])) for k in range(terms) for j in range(n)])
    add("Real", "d->resolution", "fixed", "parameter", "fixed",
        per_joint("resolution", "the encoder's count at the joint", lin, world.resolution))
    add("Real", "&d->noise_counts", "fixed", "parameter", "fixed",
        [("noise_counts", "standard deviation of the encoder noise before quantisation, in "
          "counts", "1", float(world.noise_counts))])
    add("Integer", "&d->substeps", "fixed", "parameter", "fixed",
        [("substeps", "RK4 steps per sample", None, int(world.substeps))], lo=1.0)
    if world.drives is not None:
        from smcgen.simulate.actuators import PARAMS

        params = world.drives.params
        add("Real", "d->drive", "fixed", "parameter", "fixed",
            [(f"drive.{names[j]}.{k}", f"drive parameter {k} of joint {names[j]} "
              "(simulate/actuators.py, at the output side)", None, float(params[j, i]))
             for j in range(n) for i, k in enumerate(PARAMS)])
    add("Real", "&d->td", "fixed", "parameter", "fixed",
        [("td", "the sample period: the communication step", "s", float(td))])
    return out, groups
