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

from smcgen.contract import APPROACH, BLEND_TIME, ESTIMATOR_GAINS, STATUS, Gain, estimators_text
from smcgen.derive.robot import RobotModel
from smcgen.laws import gains_of_set, law_set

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
    slot: str  # the wrapper's C lvalue of the group's first element
    role: str  # "input", "output", "gain" (applied through set_gains) or "fixed"


Row = tuple[str, str, str | None, float | int | bool | None]  # name, description, unit, start


class _Table:
    """Variables in value-reference order, each group one C array or scalar of the wrapper's
    Data; a group's role follows from its causality and variability."""

    def __init__(self, model: RobotModel) -> None:
        self.names = [j.name for j in model.joints]
        prismatic = [j.motion.effort_unit == "N" for j in model.joints]
        self.prismatic = prismatic
        self.position = ["m" if p else "rad" for p in prismatic]
        self.rate = [u + "/s" for u in self.position]
        self.effort = ["N" if p else "N.m" for p in prismatic]
        self.variables: list[Variable] = []
        self.groups: list[Group] = []

    def add(self, kind: str, slot: str, causality: str, variability: str, rows: list[Row],
            lo: float | None = None, hi: float | None = None) -> None:
        first = len(self.variables)
        role = {"input": "input", "output": "output"}.get(
            causality, "fixed" if variability == "fixed" else "gain")
        self.groups.append(Group(first, len(rows), kind, slot, role))
        self.variables.extend(Variable(name, first + k, kind, causality, variability, doc, unit,
                                       start, lo, hi)
                              for k, (name, doc, unit, start) in enumerate(rows))

    def per_joint(self, prefix: str, doc: str, units: list[str | None],
                  values=None) -> list[Row]:
        return [(f"{prefix}.{name}", f"{doc}, joint {name}", units[j],
                 None if values is None else float(values[j]))
                for j, name in enumerate(self.names)]


def _unit(text: str, prismatic: bool) -> str:
    """A gain's unit for one joint: "rad/s (m/s prismatic)" is rad/s or m/s."""
    if " (" in text and text.endswith(" prismatic)"):
        rotary, linear = text[:-len(" prismatic)")].split(" (", 1)
        return linear if prismatic else rotary
    return text


def _fmi_unit(text: str) -> str:
    """FMI unit names are free strings; written without spaces, as Modelica spells them."""
    return text.replace(" ", ".") if text else "1"


def _closed(g: Gain) -> tuple[float | None, float | None]:
    """The range's closed finite ends, FMI's min and max (an open end only in the text)."""
    return (g.low if g.low_closed and math.isfinite(g.low) else None,
            g.high if g.high_closed and math.isfinite(g.high) else None)


# The integer parameters of the gains struct, described; the law's codes are the set's.
_INTEGERS = {"estimator": estimators_text(),
             "max_missed": "refused samples in a row before ERR_TIMEOUT"}
TAU_MAX = Gain("tau_max", "N m (N prismatic)", "torque limit, at most the model's drive limit")


def controller_variables(model: RobotModel, defaults: dict[str, list[float] | float | int],
                         measured_velocity: bool) -> tuple[list[Variable], list[Group]]:
    """The variables and their value-reference groups. `defaults` holds each gains field's
    default as the C's default_gains writes it (a list per joint)."""
    assert model.controller is not None
    t = _Table(model)
    n = model.n
    zeros = [0.0] * n
    t.add("Real", "d->q", "input", "continuous",
          t.per_joint("q", "measured position", t.position, zeros))
    t.add("Real", "d->qd", "input", "continuous",
          t.per_joint("qd", "measured velocity (read only when measured_velocity is true)",
                      t.rate, zeros))
    for name, field, doc, unit in REFERENCE:
        units = [unit.replace("rad", "m") if p else unit for p in t.prismatic]
        t.add("Real", f"d->ref.{field}", "input", "continuous",
              t.per_joint(name, doc, units, zeros))
    t.add("Real", "d->tau", "output", "discrete",
          t.per_joint("tau", "torque to apply (force for a prismatic joint), held until the "
                      "next step", t.effort))
    codes = ", ".join(f"{v}: {name}" for name, (v, _) in STATUS.items())
    t.add("Integer", "&d->status", "output", "discrete",
          [("status", f"the step's status, >= 0 a torque was computed, < 0 refused ({codes})",
            None, None)])
    laws = law_set(model.controller.laws)
    law_codes = ", ".join(f"{law.code}: {law.name}" for law in laws)
    t.add("Integer", "&d->law_running", "output", "discrete",
          [("law_running", f"the law the last step ran ({law_codes})", None, None)])
    t.add("Boolean", "&d->measured_velocity", "parameter", "fixed",
          [("measured_velocity", "true: the step reads the qd inputs; false: it estimates "
            "velocity from q (the TDE is matched to the choice)", None, measured_velocity)])

    declared = {g.name: g for g in (*gains_of_set(laws), BLEND_TIME, *APPROACH,
                                    *ESTIMATOR_GAINS, TAU_MAX)}
    for field, value in defaults.items():
        slot = f"d->pending.{field}"
        if field in ("law", *_INTEGERS):
            doc = _INTEGERS.get(field, f"the law to run ({law_codes}); may change at any step")
            t.add("Integer", f"&{slot}", "parameter", "tunable",
                  [(field, doc, None, int(value))], lo=None if field == "law" else 0.0)
            continue
        g = declared[field]
        variability = "fixed" if field == "td" else "tunable"  # td: the communication step
        doc = f"{g.doc}, {g.interval()}"
        if isinstance(value, list):
            units = [_fmi_unit(_unit(g.unit, p)) for p in t.prismatic]
            t.add("Real", slot, "parameter", variability, t.per_joint(field, doc, units, value),
                  *_closed(g))
        else:
            t.add("Real", f"&{slot}", "parameter", variability,
                  [(field, doc, _fmi_unit(_unit(g.unit, False)), value)], *_closed(g))
    return t.variables, t.groups


_THETA_UNITS = {"m": "kg", "hx": "kg.m", "hy": "kg.m", "hz": "kg.m", "armature": "kg.m2"}


def plant_variables(model: RobotModel, world: World, start: list[float], td: float
                    ) -> tuple[list[Variable], list[Group]]:
    """The plant FMU's variables: torques and encoder noise in; true positions and velocities,
    the encoder's reading and counts out; the world (bodies, friction, disturbance, encoder,
    drives where it has them, integration) as fixed parameters, their starts the scenario's."""
    from smcgen.derive.plant import PARAMETER_NAMES

    n, t = model.n, _Table(model)
    t.add("Real", "d->tau", "input", "continuous",
          t.per_joint("tau", "torque applied (force for a prismatic joint), held over the step",
                      t.effort, [0.0] * n))
    t.add("Real", "d->z", "input", "continuous",
          t.per_joint("z", "this sample's standard-normal encoder noise draw (0: none)",
                      ["1"] * n, [0.0] * n))
    t.add("Real", "d->x", "output", "discrete",
          t.per_joint("q", "true position", t.position))
    t.add("Real", "(d->x + N)", "output", "discrete",
          t.per_joint("qd", "true velocity", t.rate))
    t.add("Real", "d->q_meas", "output", "discrete",
          t.per_joint("q_meas", "the encoder's reading: position in whole counts", t.position))
    t.add("Integer", "d->counts", "output", "discrete",
          t.per_joint("counts", "the encoder's reading in counts", [None] * n))
    t.add("Real", "d->q_start", "parameter", "fixed",
          t.per_joint("q_start", "position at rest when initialisation ends", t.position, start))
    theta = world.theta.reshape(n, len(PARAMETER_NAMES))
    t.add("Real", "d->theta", "parameter", "fixed",
          [(f"theta.{t.names[j]}.{p}", f"true body parameter {p} of joint {t.names[j]}'s frame "
            "(derive/plant.py: mass, first moments, inertia about the joint frame, armature)",
            _THETA_UNITS.get(p, "kg.m2"), float(theta[j, k]))
           for j in range(n) for k, p in enumerate(PARAMETER_NAMES)])
    t.add("Real", "d->viscous", "parameter", "fixed",
          t.per_joint("viscous", "true viscous friction", ["N.s/m" if p else "N.m.s/rad"
                                                         for p in t.prismatic], world.viscous))
    t.add("Real", "d->coulomb", "parameter", "fixed",
          t.per_joint("coulomb", "true Coulomb friction, smoothed by tanh(v / coulomb_smoothing)",
                      t.effort, world.coulomb))
    t.add("Real", "&d->smoothing", "parameter", "fixed",
          [("coulomb_smoothing", "velocity width of the Coulomb friction's tanh", "rad/s",
            float(world.coulomb_smoothing))])
    t.add("Real", "d->dis_amp", "parameter", "fixed",
          t.per_joint("disturbance.amplitude", "amplitude of the wearer's disturbance torque",
                      t.effort, world.dis_amp))
    terms = int(world.dis_frequency.size)
    if terms:
        t.add("Real", "d->dis_freq", "parameter", "fixed",
              [(f"disturbance.frequency[{k + 1}]", "frequency of the disturbance's term", "Hz",
                float(world.dis_frequency[k])) for k in range(terms)])
        t.add("Real", "d->dis_weight", "parameter", "fixed",
              [(f"disturbance.weight[{k + 1}]", "weight of the disturbance's term", "1",
                float(world.dis_weight[k])) for k in range(terms)])
        t.add("Real", "d->dis_phase", "parameter", "fixed",
              [(f"disturbance.phase[{k + 1}].{t.names[j]}", "phase of the disturbance's term",
                "rad", float(world.dis_phase[k, j])) for k in range(terms) for j in range(n)])
    t.add("Real", "d->resolution", "parameter", "fixed",
          t.per_joint("resolution", "the encoder's count at the joint", t.position,
                      world.resolution))
    t.add("Real", "&d->noise_counts", "parameter", "fixed",
          [("noise_counts", "standard deviation of the encoder noise before quantisation, in "
            "counts", "1", float(world.noise_counts))])
    t.add("Integer", "&d->substeps", "parameter", "fixed",
          [("substeps", "RK4 steps per sample", None, int(world.substeps))], lo=1.0)
    if world.drives is not None:
        from smcgen.simulate.actuators import PARAMS

        params = world.drives.params
        t.add("Real", "d->drive", "parameter", "fixed",
              [(f"drive.{t.names[j]}.{k}", f"drive parameter {k} of joint {t.names[j]} "
                "(simulate/actuators.py, at the output side)", None, float(params[j, i]))
               for j in range(n) for i, k in enumerate(PARAMS)])
    t.add("Real", "&d->td", "parameter", "fixed",
          [("td", "the sample period: the communication step", "s", float(td))])
    return t.variables, t.groups
