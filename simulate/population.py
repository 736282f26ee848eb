"""What a campaign draws per run: a wearer (or a payload), model errors, friction, disturbance,
encoder noise and, optionally, gain errors, from stated distributions.

The distributions (`scenario.Population`; estimates, also in docs/campaign.md; a scenario's
`[campaign]` table may replace any of them):

- body height ~ Normal(1.75 m, 0.07 m) cut to [1.55, 1.95] m and body-mass index ~ Normal(25,
  3.5) cut to [18.5, 35] kg/m^2, mass = BMI height^2: adult men, roughly the spread of national
  health surveys; de Leva's segment tables are the male ones, so the population is male.
- mass and centre-of-mass error per link ~ Uniform(-0.3, 0.3), armature error ~ Uniform(-0.15,
  0.15): the bounds of the scenario's fixed pattern.
- friction scale (viscous and Coulomb together) ~ Uniform(0.5, 1.5); disturbance amplitude
  scale ~ Uniform(0.5, 1.5) and every phase ~ Uniform(0, 2 pi); encoder noise ~ Uniform(0, 0.5)
  counts; payload scale (robots without a wearer) ~ Uniform(0.5, 2.5).
- gains: with a spread s, each gain the set's laws declare in `spread` (N-SSOTSMC's and SOSMC's
  phi, lambda and k), of every joint ~ times Uniform(1 - s, 1 + s).
- drives (a campaign with --actuators, the scenario's [actuators]): spring scale ~ Uniform(0.7,
  1.3), current-loop bandwidth scale ~ Uniform(0.5, 2), delay ~ whole samples uniform in 0..2.

Each run's generator is seeded by (campaign seed, run index), so run i is the same draw in any
campaign of that seed, whatever the number of runs, the order they finish in, or the machine.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from smcgen.derive.errors import ModelError
from smcgen.derive.robot import RobotModel
from smcgen.laws import law_set, spread_gains

from .scenario import Case, Population, Scenario, WorldSpec


@dataclass(frozen=True)
class Draw:
    run: int
    seed: int  # the encoder noise of the run
    case: Case
    world: WorldSpec
    disturbance_scale: float
    gain_scale: dict[str, np.ndarray] | None  # per gain of the set's spread: (n,) factors
    drives: tuple[float, float, int] | None = None  # stiffness, bandwidth scales, delay

    def columns(self) -> dict[str, float]:
        """The draw as flat columns of the campaign's table."""
        n = self.world.mass_error.size
        out: dict[str, float] = {"run": self.run, "seed": self.seed}
        if self.case.wearer_mass is not None:
            out["wearer_mass_kg"] = self.case.wearer_mass
            out["wearer_height_m"] = self.case.wearer_height or 0.0
        else:
            out["payload_scale"] = self.case.payload_scale
        for key in ("mass_error", "com_error", "armature_error"):
            for i in range(n):
                out[f"{key}_{i + 1}"] = float(getattr(self.world, key)[i])
        out["friction_scale"] = self.world.friction_scale
        out["disturbance_scale"] = self.disturbance_scale
        out["encoder_noise_counts"] = self.world.encoder_noise_counts
        if self.drives is not None:
            out["stiffness_scale"], out["bandwidth_scale"], out["delay_samples"] = self.drives
        if self.gain_scale is not None:
            for name, row in self.gain_scale.items():
                for i in range(n):
                    out[f"gain_{name}_{i + 1}"] = float(row[i])
        return out


def _truncated_normal(rng: np.random.Generator, mean: float, sd: float, lo: float,
                      hi: float) -> float:
    for _ in range(1000):  # rejection: the cut tails are a few per cent
        x = rng.normal(mean, sd)
        if lo <= x <= hi:
            return float(x)
    return float(np.clip(mean, lo, hi))


def draw(model: RobotModel, scenario: Scenario, population: Population, seed: int, run: int,
         gain_spread: float = 0.0, actuators: bool = False) -> Draw:
    """Run `run`'s draw. With `actuators`, the world has the scenario's drives with drawn
    springs, bandwidth and delay (drawn after everything else, so the rest of the draw is the
    rigid campaign's)."""
    rng = np.random.default_rng([seed, run])
    n = model.n
    spec = scenario.world
    if spec.wearer:
        height = _truncated_normal(rng, *population.height)
        bmi = _truncated_normal(rng, *population.bmi)
        case = Case(number=run, note="drawn", wearer_mass=bmi * height * height,
                    wearer_height=height)
    else:
        case = Case(number=run, note="drawn",
                    payload_scale=float(rng.uniform(*population.payload_scale)))
    scale = float(rng.uniform(*population.disturbance))
    world = dataclasses.replace(
        spec,
        mass_error=rng.uniform(-population.mass_error, population.mass_error, n),
        com_error=rng.uniform(-population.com_error, population.com_error, n),
        armature_error=rng.uniform(-population.armature_error, population.armature_error, n),
        friction_scale=float(rng.uniform(*population.friction)),
        dis_amplitude=spec.dis_amplitude * scale,
        dis_phase=rng.uniform(0.0, 2 * np.pi, spec.dis_phase.shape),
        encoder_noise_counts=float(rng.uniform(*population.encoder_noise)))
    gains = None
    if gain_spread > 0:
        assert model.controller is not None
        names = spread_gains(law_set(model.controller.laws))
        if not names:
            raise ModelError(model.path, "--gain-spread", "no law of the controller's set "
                             f"({', '.join(model.controller.laws)}) declares gains a spread "
                             "may scale (Law.spread)")
        factors = rng.uniform(1 - gain_spread, 1 + gain_spread, (len(names), n))
        gains = dict(zip(names, factors, strict=True))
    noise_seed = int(rng.integers(2**31))
    drives = None
    if actuators:
        if scenario.actuators is None:
            scenario.actuated()  # raises: the scenario describes no drives
        assert scenario.actuators is not None
        drives = (float(rng.uniform(*population.stiffness)),
                  float(rng.uniform(*population.bandwidth)),
                  int(rng.integers(int(population.delay[0]), int(population.delay[1]) + 1)))
        world = dataclasses.replace(world, actuators=scenario.actuators.scaled(*drives))
    return Draw(run=run, seed=noise_seed, case=case, world=world,
                disturbance_scale=scale, gain_scale=gains, drives=drives)
