"""The simulated world of the closed loop, fixed before any result was looked at.

Everything here is the *true* robot the controller does not know: the exoskeleton with other
masses, centres of mass and armature than its model file, the wearer's arm, joint friction, a
bounded continuous human disturbance (the paper's Assumption 3), and the encoder that samples
it. Numbers are estimates unless a source is named; docs/ets-marse-parameters.md gives the
reasoning behind each.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from smcgen.derive.model import RobotModel

from .pinocchio_model import from_model

# Model error of the exoskeleton itself, per link (estimate: "tens of percent", fixed pattern).
MASS_ERROR = np.array([0.25, -0.20, 0.30, -0.25, 0.20, -0.30, 0.25, -0.20])
COM_ERROR = np.array([-0.20, 0.25, -0.30, 0.20, -0.25, 0.30, -0.20, 0.25])
ARMATURE_ERROR = np.array([0.10, -0.10, 0.15, -0.15, 0.10, -0.10, 0.15, -0.15])
COULOMB_SMOOTHING = 0.01  # rad/s: tanh(qd / 0.01) keeps the plant ODE non-stiff (reference file)
ENCODER_COUNTS = 2000  # per motor revolution (reference file)
ENCODER_NOISE_COUNTS = 0.25  # std of electrical noise before quantisation (estimate)


@dataclass(frozen=True)
class Subject:
    """A wearer: de Leva (1996) male segment parameters scaled to body mass and height."""

    number: int
    mass: float  # kg
    height: float  # m
    note: str

    def segments(self) -> dict[str, tuple[float, float, float, np.ndarray]]:
        """segment -> (length, mass, COM distance from the proximal joint, (It1, It2, Il))."""
        # de Leva 1996 Table 4 (male): mass fraction, COM fraction, radii of gyration; lengths
        # scaled from the reference file's 177 cm figures.
        table = {
            "upper_arm": (0.2817 / 1.77, 0.0271, 0.5772, (0.285, 0.269, 0.158)),
            "forearm": (0.2689 / 1.77, 0.0162, 0.4574, (0.276, 0.265, 0.121)),
            "hand": (0.0862 / 1.77, 0.0061, 0.7900, (0.628, 0.513, 0.401)),
        }
        out = {}
        for name, (len_frac, m_frac, com_frac, radii) in table.items():
            length = len_frac * self.height
            mass = m_frac * self.mass
            inertia = mass * (np.array(radii) * length) ** 2
            out[name] = (length, mass, com_frac * length, inertia)
        return out


SUBJECTS = {
    1: Subject(1, 75.0, 1.77, "the paper's subject-1: 30 years, 177 cm, 75 kg"),
    2: Subject(2, 88.0, 1.85, "estimate: a second healthy adult, 185 cm, 88 kg"),
}


def _human_disturbance_params(n: int, subject: Subject) -> tuple[np.ndarray, ...]:
    """f_dis_i(t) = A_i (0.6 sin(2 pi 0.35 t + p_i) + 0.4 sin(2 pi 1.3 t + r_i)): bounded by A_i,
    continuous, finite energy over the exercise. A_i: 0.4 N m at the shoulder, 0.25 N m at the
    elbow, 0.1 N m at the wrist, scaled by body mass (estimate)."""
    base = np.array([0.4, 0.4, 0.4, 0.25, 0.1, 0.1, 0.1, 0.1])[:n] * subject.mass / 75.0
    phase = np.linspace(0.3, 2.9, n)
    return base, phase, phase[::-1] * 1.7


@dataclass
class World:
    """The true plant: a Pinocchio model plus friction, disturbance and the encoder."""

    model: RobotModel
    pin_model: pin.Model
    viscous: np.ndarray
    coulomb: np.ndarray
    dis_amp: np.ndarray
    dis_phase1: np.ndarray
    dis_phase2: np.ndarray
    resolution: np.ndarray  # rad per encoder count at the joint
    subject: Subject

    def __post_init__(self) -> None:
        self.data = self.pin_model.createData()

    def disturbance(self, t: float) -> np.ndarray:
        return self.dis_amp * (0.6 * np.sin(2 * np.pi * 0.35 * t + self.dis_phase1)
                               + 0.4 * np.sin(2 * np.pi * 1.3 * t + self.dis_phase2))

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        friction = self.viscous * v + self.coulomb * np.tanh(v / COULOMB_SMOOTHING)
        return pin.aba(self.pin_model, self.data, q, v, tau - friction)

    def encoder(self, q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        noisy = q + ENCODER_NOISE_COUNTS * self.resolution * rng.standard_normal(q.size)
        return np.round(noisy / self.resolution) * self.resolution


def gear_ratios(model: RobotModel) -> np.ndarray:
    """Harmonic drives of the paper (section 4.1): 120:1 on joints 1-2, 100:1 on joints 3-7."""
    ratios = np.full(model.n, 100.0)
    ratios[:2] = 120.0
    return ratios


def _attach(pm: pin.Model, model: RobotModel, link_index: int, mass: float, com_dh: np.ndarray,
            inertia_dh: np.ndarray) -> None:
    """Add a rigid body given in DH link frame `link_index` to the joint carrying it."""
    frame = pm.frames[pm.getFrameId(model.links[link_index].name)]
    body = pin.Inertia(mass, com_dh, np.diag(inertia_dh))
    pm.appendBodyToJoint(frame.parentJoint, frame.placement.act(body), pin.SE3.Identity())


def build_world(model: RobotModel, subject: int = 1) -> World:
    pm = from_model(model)
    n = model.n
    for i in range(n):
        jid = i + 1
        link = model.links[i]
        frame = pm.frames[pm.getFrameId(link.name)]
        scale = 1.0 + MASS_ERROR[i % MASS_ERROR.size]
        body = pin.Inertia(link.mass * scale, link.com * (1.0 + COM_ERROR[i % COM_ERROR.size]),
                           link.inertia * scale)
        pm.inertias[jid] = frame.placement.act(body)
        pm.armature[i] = model.joints[i].armature * (1.0 + ARMATURE_ERROR[i % 8])
    who = SUBJECTS[subject]
    if model.name == "ets_marse":
        seg = who.segments()
        d_e, d_w = model.constants["d_e"], model.constants["d_w"]
        # Upper arm on link 3 (frame 3 at the elbow, z along the arm), forearm on link 5 (frame 5
        # at the wrist, z along the forearm), hand on link 7 (x distal): see the model file.
        _, m_u, c_u, I_u = seg["upper_arm"]
        _attach(pm, model, 2, m_u, np.array([0.0, 0.0, c_u - d_e]), I_u)
        _, m_f, c_f, I_f = seg["forearm"]
        _attach(pm, model, 4, m_f, np.array([0.0, 0.0, c_f - d_w]), I_f)
        _, m_h, c_h, I_h = seg["hand"]
        _attach(pm, model, 6, m_h, np.array([c_h, 0.0, 0.0]), I_h[[2, 0, 1]])
    else:
        # Another robot has no wearer: a payload at the last link stands in (estimate).
        payload = 1.0 * who.mass / 75.0
        _attach(pm, model, n - 1, payload, np.zeros(3), np.full(3, 1e-3 * payload))
    amp, p1, p2 = _human_disturbance_params(n, who)
    return World(model=model, pin_model=pm,
                 viscous=np.array([j.viscous for j in model.joints]),
                 coulomb=np.array([j.coulomb for j in model.joints]),
                 dis_amp=amp, dis_phase1=p1, dis_phase2=p2,
                 resolution=2 * np.pi / (ENCODER_COUNTS * gear_ratios(model)), subject=who)
