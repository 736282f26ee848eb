"""Identification: the regressor, base parameters, excitation, estimation, the written model,
the loop closed in simulation, and bad data (identify/, derive/regressor.py)."""

from __future__ import annotations

import csv
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from smcgen.derive.model import load_model
from smcgen.derive.regressor import PARAMS_PER_JOINT, Regressor, full_parameters
from smcgen.identify import excitation
from smcgen.identify.base import base_parameters, exact_number, random_states
from smcgen.identify.estimate import pseudo_inertia
from smcgen.identify.workflow import excite, prior_parameters
from smcgen.simulate.world import scenario_world

from .support import FIGURES, model, smcgen

pytestmark = pytest.mark.slow  # excitation, recording and identification runs: minutes

ROBOTS = ("ets_marse", "puma560", "stanford")
# Pinocchio's dynamic parameters per joint: m, mc (3), Ixx, Ixy, Iyy, Ixz, Iyz, Izz; ours put
# Ixz before Iyy (derive/plant.py).
PIN_ORDER = [0, 1, 2, 3, 4, 5, 7, 6, 8, 9]


@cache
def regressor(name: str) -> Regressor:
    return Regressor(model(name))


@pytest.mark.parametrize("name", ROBOTS)
def test_regressor_matches_pinocchio_column_by_column_and_the_rnea(name: str) -> None:
    m = model(name)
    world, _ = scenario_world(m)
    q, qd, qdd = random_states(m, 200, seed=3)
    Y = regressor(name)(q, qd, qdd)
    theta = full_parameters(world.theta, world.viscous, world.coulomb)
    data = world.pin_model.createData()
    worst_col = worst_tau = 0.0
    for k in range(q.shape[0]):
        Yp = pin.computeJointTorqueRegressor(world.pin_model, data, q[k], qd[k], qdd[k])
        for i in range(m.n):  # DH joint frames are Pinocchio's joint frames
            ours = Y[k][:, PARAMS_PER_JOINT * i:PARAMS_PER_JOINT * i + 10]
            theirs = Yp[:, 10 * i:10 * (i + 1)][:, PIN_ORDER]
            worst_col = max(worst_col, np.abs(ours - theirs).max() / np.abs(Yp).max())
        tau = (pin.rnea(world.pin_model, data, q[k], qd[k], qdd[k])
               + world.viscous * qd[k] + world.coulomb * np.sign(qd[k]))
        worst_tau = max(worst_tau, np.abs(Y[k] @ theta - tau).max() / np.abs(tau).max())
    FIGURES.append(f"regressor {name}: vs computeJointTorqueRegressor {worst_col:.1e}, "
                   f"Y theta vs rnea {worst_tau:.1e}")
    assert worst_col < 1e-12 and worst_tau < 1e-12


@pytest.mark.parametrize("name", ROBOTS)
def test_base_parameters_reproduce_every_effort(name: str) -> None:
    m = model(name)
    base = base_parameters(m, regressor(name))
    Y = regressor(name)(*random_states(m, 100, seed=11))  # other states than the derivation's
    rng = np.random.default_rng(5)
    for _ in range(5):
        theta = rng.standard_normal(len(base.names))
        full = Y @ theta
        reduced = base.columns(Y) @ base.project(theta)
        assert np.abs(full - reduced).max() < 1e-12 * np.abs(full).max()
    # nothing identifiable is left out: the base set spans the regressor (SVD rank, columns
    # scaled; the 'zero' columns hold round-off only)
    W = np.delete(Y.reshape(-1, Y.shape[2]), list(base.zero), axis=1)
    s = np.linalg.svd(W / np.linalg.norm(W, axis=0), compute_uv=False)
    assert s[base.size - 1] > 1e-6 * s[0] and (s.size == base.size or s[base.size] < 1e-12 * s[0])
    assert set(base.base) | set(base.dependent) | set(base.zero) == set(range(len(base.names)))


def test_ets_marse_base_parameters_are_the_classical_regrouping() -> None:
    base = base_parameters(model("ets_marse"), regressor("ets_marse"))
    text = base.expressions()
    assert base.size == 62 and len(base.zero) == 12
    # the masses beyond the elbow regroup into joint 2 at the upper arm's length, exactly
    assert "hy_2 - hz_3 - 0.28 m_4 - 0.28 m_5 - 0.28 m_6 - 0.28 m_7" in text
    assert any("0.0784 m_4" in t for t in text)  # d_e^2
    assert exact_number(0.28 * 0.28) == "0.0784" and exact_number(1 / 3) == "1/3"
    assert exact_number(np.pi) == f"{np.pi:.12g}"


@cache
def ets_excitation() -> excitation.FourierTrajectory:
    return excite(model("ets_marse"), harmonics=3, period=5.0, periods=1, iterations=12).trajectory


def test_excitation_starts_and_ends_at_rest_within_every_limit() -> None:
    m = model("ets_marse")
    traj = ets_excitation()
    t = np.linspace(0.0, traj.period, 20001)
    q, qd, qdd, qddd = traj.evaluate(t)
    lo = m.q_min
    hi = m.q_max
    vmax = m.qd_max
    assert np.all(q >= lo) and np.all(q <= hi)
    assert np.all(np.abs(qd) <= excitation.VELOCITY_SHARE * vmax + 1e-12)
    for k in (0, -1):
        assert np.abs(qd[k]).max() < 1e-12 and np.abs(qdd[k]).max() < 1e-12
        assert np.abs(q[k] - traj.q0).max() < 1e-12
    # derivatives are derivatives of each other (central differences on the fine grid)
    h = t[1] - t[0]
    for lower, upper in ((q, qd), (qd, qdd), (qdd, qddd)):
        fd = (lower[2:] - lower[:-2]) / (2 * h)
        assert np.abs(fd - upper[1:-1]).max() < 1e-5 * max(1.0, np.abs(upper).max())
    # the prior's efforts stay within their share of the drive limits on a finer grid
    th = prior_parameters(m)
    tau = regressor("ets_marse")(q[::20], qd[::20], qdd[::20]) @ th
    tau_max = m.tau_max
    assert np.all(np.abs(tau) <= excitation.TORQUE_SHARE * tau_max * 1.02)


def test_condition_number_gradient_is_exact() -> None:
    m = model("ets_marse")
    reg = regressor("ets_marse")
    base = base_parameters(m, reg)
    prob = excitation._Problem(m, base, reg, prior_parameters(m), 2, 5.0, 32)
    S = prob.sensitivities()
    x = np.random.default_rng(1).standard_normal(2 * m.n * 2 + m.n) * 0.2
    _c, g = prob.condition(x, S)
    h = 1e-6
    fd = np.array([(prob.condition(x + h * e, S)[0] - prob.condition(x - h * e, S)[0]) / (2 * h)
                   for e in np.eye(x.size)])
    assert np.abs(g - fd).max() < 1e-6 * np.abs(fd).max()
    _margin, J = prob.torque_margin(x, S)
    fdJ = np.array([(prob.torque_margin(x + h * e, S)[0] - prob.torque_margin(x - h * e, S)[0])
                    / (2 * h) for e in np.eye(x.size)]).T
    assert np.abs(J - fdJ).max() < 1e-6 * np.abs(fdJ).max()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """excite -> record on ETS-MARSE's simulated world, through the command line (short)."""
    d = tmp_path_factory.mktemp("identify")
    traj, data = d / "traj.csv", d / "data.csv"
    p = smcgen("excite", "ets_marse", "-o", str(traj), "--period", "5", "--periods", "1",
               "--harmonics", "3", "--iterations", "12")
    assert p.returncode == 0, p.stderr
    assert "condition number" in p.stdout
    p = smcgen("record", "ets_marse", str(traj), "-o", str(data))
    assert p.returncode == 0, p.stderr
    return {"dir": d, "traj": traj, "data": data}


def test_excite_record_identify_regenerate_end_to_end(recorded: dict[str, Path]) -> None:
    d = recorded["dir"]
    out = d / "ident.toml"
    p = smcgen("identify", "ets_marse", str(recorded["data"]), "-o", str(out),
               "--coulomb-smoothing", "0.01", "--json", str(d / "ident.json"))
    assert p.returncode == 0, p.stderr
    ident = load_model(out)
    assert ident.name == "ets_marse_identified"
    text = out.read_text()
    assert "data.csv by smcgen identify" in text and "not identifiable from data.csv" in text
    assert "# ETS-MARSE, the 7-DOF" in text  # the prior's comments are kept
    assert [j.name for j in ident.joints] == [j.name for j in model("ets_marse").joints]
    for i in range(ident.n):  # every written body is physically consistent
        eig = np.linalg.eigvalsh(np.array(pseudo_inertia(prior_parameters(ident)[13 * i:]),
                                          dtype=float))
        assert eig.min() > 0
    gen = d / "generated"
    p = smcgen("generate", str(out), "--out", str(gen))
    assert p.returncode == 0, p.stderr
    p = smcgen("simulate", "ets_marse", "--controller-model", str(out), "--generated", str(gen),
               "--duration", "1", "--subject", "1", "--controller", "sosmc")
    assert p.returncode == 0, p.stderr
    assert "sosmc" in p.stdout
    # identify refuses to overwrite without --force, before doing any work
    p = smcgen("identify", "ets_marse", str(recorded["data"]), "-o", str(out))
    assert p.returncode == 2 and "--force" in p.stderr


def _clarabel(args: tuple, problem, tol: float = 1e-12) -> np.ndarray:
    """The consistency problem as identify solved it before (cvxpy, Clarabel, here at tight
    tolerances): the independent solver the extended-precision barrier method is checked
    against. Written as the data misfit plus the prior's and the hold, which Clarabel solves
    more accurately than the expanded quadratic."""
    import cvxpy as cp
    from smcgen.identify import estimate

    base, R, c, prior, sizes, spread = args
    theta = cp.Variable(prior.size)
    weight = np.full(prior.size, estimate.HOLD)
    weight[list(base.base)] = 1.0
    hold = np.sqrt(estimate.MU * weight) / sizes
    cons = [theta[problem.positive] >= 0]
    for idx, A, delta in problem.bodies:
        X = sum(theta[i] * np.array(A[a], dtype=float) for a, i in enumerate(idx))
        cons.append(X - float(delta) * np.eye(4) >> 0)
    obj = (cp.sum_squares(R @ base.matrix @ theta - c)
           + cp.sum_squares(cp.multiply(1 / spread, base.matrix @ (theta - prior)))
           + cp.sum_squares(cp.multiply(hold, theta - prior)))
    cp.Problem(cp.Minimize(obj), cons).solve(
        solver=cp.CLARABEL, tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, tol_ktratio=tol,
        max_iter=500)
    return np.asarray(theta.value, dtype=float)


def test_the_consistent_fit_is_the_sdp_solvers_optimum(recorded: dict[str, Path]) -> None:
    """identify/consistency.py's barrier method against Clarabel on the same problem: the two
    optima agree to 1e-5 of each parameter's scale (Clarabel's accuracy here: at its default
    tolerances it is 20 % off in the weakly determined parameters, at 1e-12 ~1e-6), and the
    barrier's objective is no worse."""
    from smcgen.identify import estimate, workflow

    captured = {}
    real = estimate.consistent_parameters

    def spy(*args):
        captured["args"] = args
        return real(*args)

    estimate.consistent_parameters = spy
    try:
        ident = workflow.identify_file(model("ets_marse"), recorded["data"], smoothing=0.01)
    finally:
        estimate.consistent_parameters = real
    args = captured["args"]
    problem = estimate.consistency_problem(*args)
    scale = args[4]  # the prior's sizes, which the fit measures moves in
    ours = ident.estimate.theta
    theirs = _clarabel(args, problem)
    ld = np.longdouble
    f_ours, f_theirs = (float(problem.objective(x.astype(ld))) for x in (ours, theirs))
    assert problem.feasible(ours)
    gap = float(np.max(np.abs(ours - theirs) / scale))
    FIGURES.append(f"consistent fit: barrier vs Clarabel (1e-12) max |dtheta| / scale {gap:.1e}, "
                   f"objective {f_ours:.12g} vs {f_theirs:.12g}")
    assert gap < 1e-5
    assert f_ours <= f_theirs + 1e-9 * abs(f_theirs)


def test_the_api_identifies_like_the_command_line(recorded: dict[str, Path]) -> None:
    from smcgen import api

    out = recorded["dir"] / "api.toml"
    m = api.identify("ets_marse", recorded["data"], out, coulomb_smoothing=0.01, name="arm_id")
    assert m.name == "arm_id" and out.is_file()
    p = smcgen("identify", "ets_marse", str(recorded["data"]), "-o",
               str(recorded["dir"] / "cli.toml"), "--coulomb-smoothing", "0.01")
    assert p.returncode == 0, p.stderr
    cli = load_model(recorded["dir"] / "cli.toml")
    assert [lk.mass for lk in m.links] == [lk.mass for lk in cli.links]
    # the same numerics (smcgen/pinned.py): the files differ only in the robot's name
    assert out.read_text().replace("arm_id", "ets_marse_identified") == \
        (recorded["dir"] / "cli.toml").read_text()


def test_a_controller_model_of_another_robot_is_refused(recorded: dict[str, Path]) -> None:
    p = smcgen("simulate", "ets_marse", "--controller-model", "puma560", "--duration", "0.1")
    assert p.returncode == 2 and "kinematics" in p.stderr and "Traceback" not in p.stderr


def test_record_names_its_servo_and_refuses_a_folder_it_would_not_read(
        recorded: dict[str, Path], tmp_path: Path) -> None:
    """Without --controller, record tracks with the servo it generates itself, says so, and
    refuses --generated (a folder it would silently ignore) before any work."""
    out = tmp_path / "d.csv"
    p = smcgen("record", "ets_marse", str(recorded["traj"]), "-o", str(out), "--generated",
               str(tmp_path))
    assert p.returncode == 2 and "Traceback" not in p.stderr and not out.exists(), p.stderr
    assert p.stderr.strip().splitlines() == [
        "smcgen: error: --generated: (option): names the folder of --controller's law; without "
        "--controller, record generates the bench's servo itself"], p.stderr
    p = smcgen("record", "ets_marse", str(recorded["traj"]), "-o", str(out))
    assert p.returncode == 0 and "tracked by the bench's servo" in p.stdout, p.stderr


def _rows(path: Path) -> list[list[str]]:
    with path.open(newline="") as fh:
        return list(csv.reader(fh))


def _write(path: Path, rows: list[list[str]]) -> Path:
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return path


def _bad_files(recorded: dict[str, Path], d: Path) -> dict[str, tuple[Path, str, list[str]]]:
    rows = _rows(recorded["data"])
    header, body = rows[0], rows[1:]
    out = {}
    nan = [r[:] for r in body]
    nan[500][3] = "nan"
    out["nan row"] = (_write(d / "nan.csv", [header, *nan]), "non-finite", [])
    out["too short"] = (_write(d / "short.csv", [header, *body[:300]]), "too short", [])
    cut = [r[:-1] for r in rows]
    out["column count"] = (_write(d / "cols.csv", cut), "expected 15 columns", [])
    deg = [header] + [[r[0]] + [repr(float(v) * 57.29577951308232) for v in r[1:8]] + r[8:]
                      for r in body]
    deg[0] = ["t"] + [h.split(" [")[0] for h in header[1:8]] + header[8:]
    out["degrees as radians"] = (_write(d / "deg.csv", deg), "in degrees?", [])
    # far outside in either unit: the arm itself went there, which no unit explains
    off = [header] + [[r[0], repr(float(r[1]) + 300.0), *r[2:]] for r in body]
    out["left the range"] = (_write(d / "off.csv", off), "did the controller lose track", [])
    unit = [[header[0], header[1].replace("[rad]", "[furlong]"), *header[2:]], *body]
    out["unknown unit"] = (_write(d / "unit.csv", unit), "unit 'furlong'", [])
    cur = [[h.replace("tau_", "current_").replace("[N m]", "[A]") for h in header], *body]
    out["currents, no constant"] = (_write(d / "cur.csv", cur), "--torque-constant", [])
    txt = [r[:] for r in body]
    txt[10][2] = "twelve"
    out["text"] = (_write(d / "txt.csv", [header, *txt]), "'twelve' is not a number", [])
    jit = [r[:] for r in body]
    jit[100][0] = repr(float(jit[100][0]) + 2e-4)
    out["non-uniform time"] = (_write(d / "jit.csv", [header, *jit]), "uniformly sampled", [])
    still = [header] + [[*r[:1], body[0][1], *r[2:]] for r in body]
    out["a joint at rest"] = (_write(d / "still.csv", still), "not exciting", [])
    out["constant-current option"] = (recorded["data"], "--torque-constant",
                                      ["--torque-constant", "0,1"])
    n = (len(header) - 1) // 2
    tiny = [[*r[:1 + n], *(repr(float(x) * 1e-308) for x in r[1 + n:])] for r in body]
    out["efforts of 1e-308"] = (_write(d / "tiny.csv", [header, *tiny]), "of the drive limit",
                                [])
    huge = [r[:] for r in body]
    huge[5][1 + n] = "1e308"
    out["one effort of 1e308"] = (_write(d / "huge.csv", [header, *huge]),
                                  "1e+308, 2.5e+306x the drive limit", [])
    from smcgen.identify.data import MAX_RECORDING_ROWS

    many = d / "many.csv"  # short rows, well inside the byte cap: refused before parsing
    with many.open("w") as fh:
        fh.write(",".join(header) + "\n")
        fh.write(("0," * (len(header) - 1) + "0\n") * (MAX_RECORDING_ROWS + 1))
    out["more rows than identified at once"] = (many, f"at most {MAX_RECORDING_ROWS:,}", [])
    return out


def test_bad_data_ends_in_one_line_and_exit_2(recorded: dict[str, Path], tmp_path: Path) -> None:
    for label, (path, needle, extra) in _bad_files(recorded, tmp_path).items():
        out = tmp_path / f"{path.stem}_identified.toml"
        p = smcgen("identify", "ets_marse", str(path), "-o", str(out), *extra)
        lines = p.stderr.strip().splitlines()
        assert p.returncode == 2, (label, p.stderr)
        assert len(lines) == 1 and lines[0].startswith("smcgen: error: "), (label, p.stderr)
        assert needle in lines[0], (label, lines[0])
        assert "Warning" not in p.stderr and len(lines[0]) < 400, (label, p.stderr)
        assert not out.exists(), label


def test_the_exercise_alone_is_not_exciting(tmp_path: Path) -> None:
    """Two joints move and the rest hold: identification must refuse, not guess."""
    from smcgen.identify.record import record, write_recording

    m = model("ets_marse")
    _, exercise = scenario_world(m)
    run, _ = record(m, exercise, duration=4.0)
    data = tmp_path / "exercise.csv"
    write_recording(run, m, data)
    p = smcgen("identify", "ets_marse", str(data), "-o", str(tmp_path / "x.toml"))
    assert p.returncode == 2 and "not exciting" in p.stderr


def test_identification_closes_the_loop_in_simulation(tmp_path: Path) -> None:
    """excite, record on the perturbed world with a wearer, identify, regenerate, compare:
    the study behind the README's table, short."""
    from smcgen.identify.study import run_study

    # Four periods of a short series: over two, the wearer's disturbance (0.35 and 1.3 Hz, no
    # harmonic of 0.2 Hz) does not average out and biases the viscous/Coulomb split by up to
    # 6 % of the largest base parameter, depending on the optimiser's path; over four, < 1 %.
    s = run_study(model("ets_marse"), tmp_path / "study", harmonics=3, period=5.0, periods=4,
                  iterations=12, duration=3.0)
    rows = [r for r in s.to_json()["base"]]
    scale = max(abs(r["true"]) for r in rows)
    err_prior = max(abs(r["prior"] - r["true"]) for r in rows) / scale
    err_ident = max(abs(r["identified"] - r["true"]) for r in rows) / scale
    held = s.prediction[0]
    by = {(t["case"], t["controller"]): t for t in s.table3}
    sosmc = by[(1, "sosmc")]["rms_error_deg"]
    FIGURES.append(f"identification (short): base error {err_prior:.1%} -> {err_ident:.1%} of "
                   f"the largest; held-out torque RMS {held['prior']:.3f} -> "
                   f"{held['identified']:.3f} N m (true model {held['true']:.3f}); SOSMC "
                   f"{sosmc['prior']:.3f} -> {sosmc['identified']:.3f} deg")
    assert err_ident < 0.05 < err_prior
    assert held["identified"] < 0.2 * held["prior"]
    assert held["identified"] < 2 * held["true"]
    assert sosmc["identified"] < 0.5 * sosmc["prior"]
    load_model(s.identified.path)


def test_data_the_model_cannot_explain_are_named(recorded: dict[str, Path],
                                                 tmp_path: Path) -> None:
    """Negated efforts give a physically consistent model that explains nothing: identify says
    so per joint (it wrote such models without a word); the recording itself gives no
    warning."""
    rows = _rows(recorded["data"])
    header, body = rows[0], rows[1:]
    n = (len(header) - 1) // 2
    negated = _write(tmp_path / "negated.csv",
                     [header, *([*r[:1 + n], *(repr(-float(x)) for x in r[1 + n:])]
                                for r in body)])
    p = smcgen("identify", "ets_marse", str(negated), "-o", str(tmp_path / "neg.toml"))
    warned = [ln for ln in p.stderr.splitlines() if "the data do not support the model" in ln]
    assert p.returncode == 0 and warned and all("joint " in ln for ln in warned), p.stderr
    assert all("is the column negated?" in ln for ln in warned), warned
    # efforts in another unit: a consistent body of scaled masses fits them, so only their
    # size against what the prior predicts along the motion tells; every joint is named
    small = _write(tmp_path / "small.csv",
                   [header, *([*r[:1 + n], *(repr(float(x) * 1e-6) for x in r[1 + n:])]
                              for r in body)])
    p = smcgen("identify", "ets_marse", str(small), "-o", str(tmp_path / "small.toml"))
    warned = [ln for ln in p.stderr.splitlines() if "times what the prior model predicts" in ln]
    assert p.returncode == 0 and len(warned) == n, p.stderr
    p = smcgen("identify", "ets_marse", str(recorded["data"]), "-o", str(tmp_path / "ok.toml"),
               "--coulomb-smoothing", "0.01")
    assert p.returncode == 0 and "warning" not in p.stderr, p.stderr


def test_a_cutoff_that_lets_the_noise_in_is_named(recorded: dict[str, Path],
                                                  tmp_path: Path) -> None:
    """At --cutoff 400 Hz the twice-differentiated positions are mostly quantisation noise and
    the wrists' efforts go unexplained; the warning names the cutoff as the likely cause, not
    only swapped or negated columns (the round-four report's valid recording at 400, 600 and
    999 Hz, which the barrier solver once gave up on: now each identifies)."""
    for hz in ("400", "999"):
        p = smcgen("identify", "ets_marse", str(recorded["data"]), "-o",
                   str(tmp_path / f"c{hz}.toml"), "--cutoff", hz)
        assert p.returncode == 0, p.stderr
        doubts = [ln for ln in p.stderr.splitlines() if ": joint " in ln]
        assert doubts, p.stderr
        warned = [ln for ln in doubts if "warning" in ln]
        assert all(f"at --cutoff {hz} Hz" in ln for ln in warned), warned


def test_the_residuals_correlation_time_counts_independent_samples() -> None:
    """White noise spans one row per sample; a slow sinusoid in noise, tens (what the
    wearer's 0.35 Hz disturbance is to rows at 40 Hz); a constant residual, 1."""
    from smcgen.identify.estimate import correlation_factor

    rng = np.random.default_rng(3)
    white = correlation_factor(rng.standard_normal(4000))
    t = np.arange(4000) / 40.0
    slow = correlation_factor(np.sin(2 * np.pi * 0.35 * t) + 0.1 * rng.standard_normal(t.size))
    assert 0.8 < white < 1.3, white
    assert slow > 20, slow
    assert correlation_factor(np.ones(100)) == 1.0


def test_a_direction_the_data_barely_see_is_held_and_named() -> None:
    """held_directions on a problem with one direction seen 1e-3 as well as the others: it is
    the one listed, the data decide ~0 of it, and least squares alone would have moved it 50
    prior standard deviations where the fit moved it 0.005."""
    from smcgen.identify.estimate import held_directions

    R = np.diag([10.0, 10.0, 0.01])
    spread = np.ones(3)
    held = held_directions(R, spread, np.zeros(3), np.array([1.0, 1.0, 50.0]),
                           np.array([1.0, 1.0, 0.005]))
    assert len(held) == 1
    h = held[0]
    assert h.terms[0][0] == 2 and h.share < 1e-3
    assert h.moved == pytest.approx(0.005) and h.least_squares == pytest.approx(50.0)
    text = h.describe(["a", "b", "Izz_3 + 0.1538600625 m_4"])
    assert "[Izz_3 + 0.1538600625 m_4]" in text and "decide 0%" in text


def test_a_recording_that_leaves_a_joints_range_is_refused() -> None:
    from types import SimpleNamespace

    from smcgen.derive.errors import ModelError
    from smcgen.identify.record import check_within_range

    m = model("ets_marse")
    t = np.arange(10) * 1e-3
    mid = 0.5 * (m.q_min + m.q_max)
    q = np.tile(mid, (10, 1))
    check_within_range(SimpleNamespace(t=t, q=q, q_d=q), m, "nsotsmc")
    q2 = q.copy()
    q2[7, 2] = m.q_max[2] + 0.1 * (m.q_max[2] - m.q_min[2])
    with pytest.raises(ModelError, match="leave its range") as info:
        check_within_range(SimpleNamespace(t=t, q=q2, q_d=q), m, "nsotsmc")
    assert info.value.field == f"joints.{m.joints[2].name}"


def test_a_joint_its_friction_holds_still_cannot_be_excited(tmp_path: Path) -> None:
    """Coulomb friction of 60 % of the drive limit leaves no effort to move with (Talos's URDF
    writes friction 1 N m on a 1 N m gripper): one line naming the field, exit 2."""
    text = (Path(model("ets_marse").path).read_text()
            .replace("friction = { viscous = 0.3, coulomb = 0.5 }",
                     "friction = { viscous = 0.3, coulomb = 5000 }", 1))
    path = tmp_path / "stuck.toml"
    path.write_text(text)
    p = smcgen("excite", str(path), "-o", str(tmp_path / "x.csv"))
    assert p.returncode == 2, p.stderr
    assert ".friction: Coulomb friction 5000 N m" in p.stderr and len(p.stderr.splitlines()) == 1
    assert not (tmp_path / "x.csv").exists()
