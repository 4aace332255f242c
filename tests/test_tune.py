"""``fnnsmc-cg tune`` (:mod:`fnnsmc_cg.tune`): bad input stops before any work in one line; the
decision variables map to the start at z = 0 and stay in their box; the search's margins agree with
the project's exact sampled margins (and a gain mutation makes a constraint fail); CMA-ES solves a
constrained test problem; an impossible constraint is an infeasible result (exit 5, nothing
written); a tuned file carries its record and is accepted by ``simulate --params``; Ctrl-C keeps the
best feasible point."""
import dataclasses
import math
import tomllib

import numpy as np
import pytest

from fnnsmc_cg import cli
from fnnsmc_cg.params_file import design_model, params_text, read_overrides, read_record, write_params
from fnnsmc_cg.presets import controller_for
from fnnsmc_cg.tune import TuneSpec, disk_alpha, make_variables, parse_bound
from fnnsmc_cg.tune.solvers import cmaes, rank_key, restore
from symbolic.errors import ConfigError


@pytest.fixture(scope="module")
def fnnsmc():
    return controller_for("fnnsmc", None)


def _main(capsys, *argv):
    code = cli.main(["tune", *argv])
    out, err = capsys.readouterr()
    return code, out, err


# -- bad input: one line, exit 2, before any work -------------------------------------------------
SLOW = pytest.mark.slow       # these build the controller first (about 0.2-0.6 s)


@pytest.mark.parametrize("argv, match", [
    (["--budget", "0"], "--budget: expected a number of seconds > 0"),
    (["--budget", "-3"], "--budget: expected a number of seconds > 0"),
    (["--budget", "nan"], "--budget"),
    (["--scenario", " "], "--scenario"),
    (["--bound", "Kp=5:1"], "0 < LO <= HI"),
    (["--starts", "0"], "--starts"),
    (["--payload", "3:1"], "--payload"),
    (["--points", "0"], "--points"),
    pytest.param(["--bound", "Kp=1e6:1e7"], "leaves no candidate", marks=SLOW),
    pytest.param(["--bound", "Nope=1:2"], "not a tuned group", marks=SLOW),
    pytest.param(["--span", "1"], "--span: expected a number > 1", marks=SLOW),
    pytest.param(["--bound", "Kp=1e6:1e7", "--variables", "bandwidth"], "leaves no candidate", marks=SLOW),
])
def test_bad_input_one_line_exit_2(tmp_path, capsys, argv, match):
    out_file = tmp_path / "t.toml"
    code, out, err = _main(capsys, "--controller", "fnnsmc", *argv, "--out", str(out_file))
    assert code == 2, err
    assert match in err and err.count("\n") == 1, err
    assert not out_file.exists()


@pytest.mark.slow
def test_params_file_for_another_arm_is_refused(tmp_path, capsys):
    other = write_params(tmp_path / "pid.toml", controller_for("pid", None), "pid", design_model(None))
    code, _out, err = _main(capsys, "--controller", "fnnsmc", "--params", str(other), "--out", str(tmp_path / "t.toml"))
    assert code == 2 and "for another controller" in err and err.count("\n") == 1


def test_variables_refuse_bounds_without_a_candidate(fnnsmc):
    with pytest.raises(ConfigError, match="leaves no candidate"):
        make_variables(fnnsmc, fnnsmc.p0, bounds=[("Kp", 1e6, 1e7)])
    with pytest.raises(ConfigError, match="not a tuned group"):
        make_variables(fnnsmc, fnnsmc.p0, bounds=[("Ts", 1e-3, 1e-3)])
    with pytest.raises(ConfigError, match="--span"):
        make_variables(fnnsmc, fnnsmc.p0, span=0.5)


def test_tune_spec_refuses_an_empty_scenario_set():
    with pytest.raises(ConfigError, match="empty set"):
        TuneSpec("fnnsmc", None, ())


# -- the decision variables ------------------------------------------------------------------------
def test_variables_joint_structure(fnnsmc):
    v = make_variables(fnnsmc, fnnsmc.p0)
    assert v.names[0] == "s[Lambda[0]]" and "s[Theta_w]" in v.names and not any("Ts" in nm for nm in v.names)
    assert np.array_equal(v.params(np.zeros(v.size)), fnnsmc.p0)
    z = np.zeros(v.size)
    z[v.names.index("s[Kp[1]]")] = math.log(3.0)          # one entry alone
    p = v.params(z)
    assert p[fnnsmc.param_index("Kp[1]")] == pytest.approx(3.0 * fnnsmc.p0[fnnsmc.param_index("Kp[1]")], rel=1e-12)
    assert np.count_nonzero(p != fnnsmc.p0) == 1
    far = v.params(np.full(v.size, 100.0))                 # clipped to the box: x100 (SPAN)
    assert far[fnnsmc.param_index("Kp[0]")] == pytest.approx(100 * fnnsmc.p0[fnnsmc.param_index("Kp[0]")], rel=1e-9)


def test_variables_start_exponents_and_box(fnnsmc):
    v = make_variables(fnnsmc, fnnsmc.p0, structure="bandwidth", span=10)
    assert v.names[:2] == ("b[0]", "b[1]") and "r[Kp]" in v.names and "r[Ts]" not in v.names
    assert np.array_equal(v.params(np.zeros(v.size)), fnnsmc.p0)
    z = np.zeros(v.size)
    z[0] = math.log(2.0)                       # joint 0's bandwidth x 2: Lambda, Kp x 2, P x 4, joint 1 unchanged
    p = v.params(z)
    for g, k in (("Lambda", 1), ("Kp", 1), ("P", 2)):
        i0, i1 = fnnsmc.param_index(f"{g}[0]"), fnnsmc.param_index(f"{g}[1]")
        assert p[i0] == pytest.approx(fnnsmc.p0[i0] * 2.0 ** k, rel=1e-12) and p[i1] == fnnsmc.p0[i1]
    assert p[fnnsmc.param_index("Theta_w")] == fnnsmc.p0[fnnsmc.param_index("Theta_w")]
    far = v.params(np.full(v.size, 100.0))    # clipped to the box: every gain within x10 (P within x10^3)
    i = fnnsmc.param_index("Kp[0]")
    assert far[i] == pytest.approx(fnnsmc.p0[i] * 100.0, rel=1e-9)
    vb = make_variables(fnnsmc, fnnsmc.p0, bounds=[parse_bound("Kp=40:60")], structure="bandwidth")
    assert np.all(vb.params(np.full(vb.size, 100.0))[vb.index["Kp"]] <= 60.0)


def test_disk_alpha_gives_the_margins():
    a = disk_alpha(6.0, 35.0)
    gm_db = 20 * math.log10((1 + a / 2) / (1 - a / 2))
    pm = math.degrees(2 * math.atan(a / 2))
    assert gm_db == pytest.approx(6.0, abs=1e-9) and pm >= 35.0
    assert disk_alpha(1.0, 60.0) == pytest.approx(2 * math.tan(math.radians(30)), rel=1e-12)


# -- the solver -----------------------------------------------------------------------------------
@pytest.mark.slow
def test_cmaes_constrained_quadratic():
    # min |x - (1, 2, 3)|^2 subject to x0 + x1 + x2 <= 3 in the box [-5, 5]: the projection (0, 1, 2)
    target = np.array([1.0, 2.0, 3.0])

    def evaluate(X):
        return np.sum((X - target) ** 2, axis=1), np.maximum(X.sum(axis=1) - 3.0, 0.0)
    res = cmaes(evaluate, np.zeros(3), -5 * np.ones(3), 5 * np.ones(3), seed=1, max_iter=300)
    assert res["v"] <= 0
    np.testing.assert_allclose(res["x"], [0.0, 1.0, 2.0], atol=0.05)
    assert rank_key(1.0, 0.0) < rank_key(0.0, 1e-9)   # any feasible point ranks before any infeasible one


def test_restore_finds_a_per_coordinate_feasible_point():
    # each coordinate must reach log(20) (a gain x20, beyond the first steps); inert coordinate 3
    need = math.log(20.0)

    def evaluate(X):
        return np.zeros(len(X)), np.sum(np.maximum(need - X[:, :3], 0.0), axis=1)
    res = restore(evaluate, np.zeros(4), -5 * np.ones(4), 5 * np.ones(4))
    assert res["v"] == 0 and np.all(res["x"][:3] >= need) and res["x"][3] == 0.0
    stuck = restore(evaluate, np.zeros(4), -5 * np.ones(4), np.full(4, 1.0))   # the box forbids it: stays infeasible
    assert stuck["v"] > 0


# -- the constraints: agree with the project's exact margins; a mutation fails ------------------
@pytest.mark.slow
def test_linear_constraints_match_the_exact_margins_and_can_fail(fnnsmc):
    from fnnsmc_cg import linearize as lz
    from fnnsmc_cg.tune import constraints as C
    spec = TuneSpec("fnnsmc", None, ("nominal",))
    st = C.linear_setup(spec, fnnsmc)
    r = C.linear_constraints(st, spec, fnnsmc.p0)
    loops = lz.linearize_loop_along(fnnsmc, st.times, model=st.plant, scenario=st.scenario, params=fnnsmc.p0,
                                    nominal=st.nominal)
    exact = min(m.disk_margin for lp in loops for m in lz.joint_margins(lp, fnnsmc.Ts, exact_delay=False))
    assert r["disk"] == pytest.approx(exact, rel=0.02)              # the grid against the zoomed search
    assert r["g"]["stability"] < 0 and max(r["g"]["disk_margin[0]"], r["g"]["disk_margin[1]"]) > 0     # the paper preset: 0.53 < 0.66
    v = make_variables(fnnsmc, fnnsmc.p0, structure="bandwidth")
    z = np.zeros(v.size)
    z[v.names.index("r[Kp]")] = math.log(10.0)                       # Kp x 10: the sampled loop goes unstable
    bad = C.linear_constraints(st, spec, v.params(z))
    assert bad["g"]["stability"] > 0 and bad["rho"] > 1


@pytest.mark.slow
def test_active_set_point_changes_the_verdict_verification_agrees(fnnsmc):
    """The search's set at t = 0.5 s only (Ms 1.77 there, 2.64 at t = 0): the preset passes the search
    with Ms <= 2.2 and fails the verification's 40 points; the active set adds t = 0 (and 1 s) and
    the search's verdict becomes the verification's.  Without it (``add = 0``) the gap stays."""
    import dataclasses
    from fnnsmc_cg.linearize.models import reference_period
    from fnnsmc_cg.loop_checks import FULL_POINTS, robustness_check, sampled_stability_check
    from fnnsmc_cg.tune import driver
    from fnnsmc_cg.tune.problem import build_controller
    spec = TuneSpec("fnnsmc", None, ("nominal",), duration=0.05, disk_min=0.6, ms_max=2.2)
    ctrl = build_controller(spec)
    v = make_variables(ctrl, ctrl.p0)
    with driver._Pool("local", 1, None) as pool:
        runs = {}
        for add in (0, 2):
            ev = driver.Evaluator(spec, ctrl, v, pool)
            ev.setup = dataclasses.replace(ev.setup, times=np.array([0.5]))
            c = ev.candidates(np.zeros((1, v.size)))[0]
            assert c.feasible and c.linear["Ms"] == pytest.approx(1.771, abs=0.01)   # passes the search
            T = np.arange(FULL_POINTS) * (reference_period(ev.setup.scenario) / FULL_POINTS)
            runs[add] = (ev.refine(T, add), ev)
    stab = sampled_stability_check(ctrl, ev.setup.plant, ev.setup.scenario, ctrl.p0, points=FULL_POINTS)
    assert not robustness_check(stab, disk_min=spec.disk_min, ms_max=spec.ms_max).holds     # fails verification
    assert runs[0][0] == 0 and runs[0][1].best.feasible                       # without the active set: the gap
    added, ev = runs[2]
    assert added == 2 and 0.0 in ev.added and not ev.best.feasible
    assert ev.best.g["Ms"] > 0 and ev.best.linear["Ms"] == pytest.approx(stab.figures["Ms"], rel=1e-3)
    assert ev.best.linear["binding"]["Ms_t"] in (0.0, 1.0)


@pytest.mark.slow
def test_diagnosis_binding_joint_and_pd_reference(fnnsmc):
    """The paper preset: Ms 2.64 at t = 0 on joint 2, peaking at Nyquist (joint 2's crossover w_c Ts
    1.1); a PD with the same crossovers on the same sampled plant has Ms > 2 too (structural); the PD
    at a low bandwidth meets the bounds (the reference can pass), and with Ms <= 3 nothing binds."""
    import dataclasses
    from fnnsmc_cg.linearize.models import reference_period
    from fnnsmc_cg.tune import constraints as C
    from fnnsmc_cg.tune.diagnose import diagnose, pd_margins
    spec = TuneSpec("fnnsmc", None, ("nominal",))
    st = C.linear_setup(spec, fnnsmc)
    T = np.arange(40) * (reference_period(st.scenario) / 40)
    d = diagnose(st, spec, fnnsmc.p0, T)
    assert d.t_Ms == 0.0 and d.joint_Ms == 1 and d.w_peak_Ts > 3.0 and d.crossover_Ts[1] > 1.0
    assert d.Ms == pytest.approx(2.64, abs=0.01) and d.pd_Ms > 2 and d.structural
    assert "STRUCTURAL (sampling" in d.sentence(2.0, spec.disk_min)
    one, Ts = np.eye(1), fnnsmc.Ts
    disk, Ms = pd_margins(one, [0.05 / Ts / 2.058], Ts, scaled=True)        # the scalar sampled PD at w_c Ts 0.05
    assert Ms < 1.3 and disk > 1.0 and 0.3 < d.pd_limit_Ts < 1.0 and d.cause == "sampling" and d.scalar_Ms > 2
    assert pd_margins(one, [1.1 / Ts / 2.058], Ts, scaled=True)[1] > 2.0   # and at joint 2's 1.1: it fails too
    M = np.array([[1.0, 0.0], [0.0, 0.01]])                                  # uncoupled: equal to the scalar loops
    assert pd_margins(M, [20.0, 200.0], Ts, scaled=False)[1] == pytest.approx(
        max(pd_margins(one, [w], Ts, scaled=True)[1] for w in (20.0, 200.0)), rel=1e-6)
    assert not pd_margins(one, [3.0 / Ts], Ts, scaled=True)[1] < math.inf  # far past Nyquist: unstable
    loose = diagnose(st, dataclasses.replace(spec, ms_max=3.0, disk_min=0.5), fnnsmc.p0, T)
    assert not loose.structural and loose.cause == "controller"


_ERD = __import__("pathlib").Path(__import__("sys").prefix) / "lib/python3.11/site-packages/cmeel.prefix/share/example-robot-data/robots"
_Z1 = _ERD / "z1_description/urdf/z1.urdf"


@pytest.mark.slow
@pytest.mark.skipif(not _Z1.exists(), reason="example-robot-data not installed")
def test_diagnosis_friction_cause_on_the_z1():
    """The Z1's CT (the rule's gains, its friction feed-forward on the measured velocity on every
    joint, as (17)): Ms 61 at t = 3.93 s on joint 5, where the linearised Coulomb slope
    and its feed-forward one sample late make an inner loop of gain ~0.98; without the friction the
    same gains meet Ms <= 2 (the cause: friction).  Mutation: the frictionless arm has no friction cause."""
    import dataclasses
    from fnnsmc_cg.linearize.models import reference_period
    from fnnsmc_cg.robot_formats import RobotSpec
    from fnnsmc_cg.tune import constraints as C
    from fnnsmc_cg.tune.diagnose import diagnose
    from fnnsmc_cg.tune.problem import build_controller
    spec = TuneSpec("ct", RobotSpec(str(_Z1), tip="link06"), ("sine",), duration=0.1, friction_feedforward="measured")
    ctrl = build_controller(spec)
    st = C.linear_setup(spec, ctrl)
    T = np.arange(40) * (reference_period(st.scenario) / 40)
    d = diagnose(st, spec, ctrl.p0, T)
    assert d.cause == "friction" and d.joint_Ms == 4 and d.Ms > 20 and max(d.nyquist_gain) > 0.9
    assert d.no_friction[1] < spec.ms_max and d.no_friction[0] > spec.disk_min
    assert "STRUCTURAL (friction" in d.sentence(spec.ms_max, spec.disk_min)

    def bare(m):
        f = m.friction
        return m.with_friction(dataclasses.replace(f, viscous=(0.0,) * len(f.viscous), coulomb=(0.0,) * len(f.coulomb)))
    clean = dataclasses.replace(st, plant=bare(st.plant), nominal=bare(st.nominal))
    d2 = diagnose(clean, spec, ctrl.p0, T)
    assert d2.cause != "friction" and d2.no_friction is None and d2.Ms < 2


def test_lyapunov_constraint_can_fail(fnnsmc):
    from fnnsmc_cg.tune.constraints import lyapunov_constraints
    spec = TuneSpec("fnnsmc", None, ("nominal",), chain_ks=True, d_e=0.5 * math.sqrt(2))
    g = lyapunov_constraints(spec, fnnsmc, fnnsmc.p0)
    assert g["lyapunov_kr"] <= 0 and g["lyapunov_Ks"] > 0            # Ks = 0.09 < d_e + xi_0 = 0.81
    p = fnnsmc.param_vector(Ks=1.0)
    assert lyapunov_constraints(spec, fnnsmc, p)["lyapunov_Ks"] <= 0


# -- the file ---------------------------------------------------------------------------------------
def test_record_tables_round_trip_and_are_checked(tmp_path, fnnsmc):
    model = design_model(None)
    rec = {"tune": {"objective": "rms", "starts": [{"start": 0, "feasible": True}], "constraints": {"a": 1.0}},
           "verification": {"verdict": "verified", "checks": [{"name": "x", "holds": True}]}}
    path = write_params(tmp_path / "t.toml", fnnsmc, "fnnsmc", model, records=rec)
    assert read_overrides(path, fnnsmc, "fnnsmc", model)
    back = read_record(path)
    assert back["tune"]["starts"] == [{"start": 0, "feasible": True}] and back["verification"]["verdict"] == "verified"
    bad = tmp_path / "bad.toml"
    bad.write_text('tune = "not a table"\n' + params_text(fnnsmc, "fnnsmc", model))
    with pytest.raises(ConfigError, match="expected a table"):
        read_overrides(bad, fnnsmc, "fnnsmc", model)
    with pytest.raises(ConfigError, match="expected tables of"):
        params_text(fnnsmc, "fnnsmc", model, records={"other": {}})


# -- end to end (paper arm, short horizon, tiny budget) --------------------------------------------
@pytest.mark.slow
def test_infeasible_is_a_result_nothing_written(tmp_path, capsys):
    out_file = tmp_path / "t.toml"
    code, out, err = _main(capsys, "--controller", "fnnsmc", "--duration", "0.5", "--budget", "0.5", "--method", "es",
                           "--ms-max", "1.0001", "--out", str(out_file))
    assert code == 5, err
    assert "infeasible" in err and "Ms" in err and not out_file.exists()
    last = err.strip().splitlines()[-1]
    assert last.startswith("tune: infeasible") and "binding: Ms" in last and "a sampled PD alone" in last and "STRUCTURAL" in last


@pytest.mark.slow
def test_tuned_file_is_written_verified_and_accepted(tmp_path, capsys):
    out_file = tmp_path / "t.toml"
    code, out, err = _main(capsys, "--controller", "fnnsmc", "--duration", "0.5", "--budget", "1", "--method", "both",
                           "--disk-min", "0.4", "--ms-max", "3", "--out", str(out_file))
    assert code in (0, 4), err                 # 4: the paper preset's Ks is below the chain's bound (a finding)
    doc = tomllib.loads(out_file.read_text())
    assert doc["tune"]["feasible"] is True and doc["tune"]["objective_value"] <= doc["tune"]["start_objective"]
    names = {c["name"] for c in doc["verification"]["checks"]}
    assert {"loop:sampled_stability", "tune:margins", "lyapunov_paper:gain_condition"} <= names
    assert doc["verification"]["verdict"].startswith("verified" if code == 0 else "NOT verified")
    assert cli.main(["simulate", "--controller", "fnnsmc", "--params", str(out_file), "--duration", "0.2"]) == 0


@pytest.mark.slow
def test_ctrl_c_keeps_the_best_feasible_point(monkeypatch):
    from fnnsmc_cg.tune import driver

    def interrupted(evaluate, x0, lower, upper, **kw):
        evaluate(np.array([x0, np.full_like(x0, 0.05)]))
        raise KeyboardInterrupt
    monkeypatch.setattr(driver, "cmaes", interrupted)
    spec = TuneSpec("fnnsmc", None, ("nominal",), duration=0.3, disk_min=0.4, ms_max=3.0)
    res = driver.tune(spec, budget=5, method="es", progress=False)
    assert res.interrupted and res.feasible and res.evaluations == 3


# -- --friction-feedforward: a built choice of the controller's nominal model ---------------------
@pytest.mark.slow
def test_friction_feedforward_choice_builds_the_controller_without_coulomb():
    from fnnsmc_cg.robot_formats import resolve_robot
    from fnnsmc_cg.tune.problem import build_controller
    model = resolve_robot("tests/data/paper_arm.urdf")          # Coulomb 0.8, 0.5 N m, no viscous
    fc = np.asarray(model.friction.coulomb, float)
    q, qd = np.zeros(model.n), np.array([0.3, -0.2])
    spec = lambda ff: TuneSpec("ct", "tests/data/paper_arm.urdf", ("sine",), friction_feedforward=ff)  # noqa: E731
    tau = {}
    for ff in ("rule", "viscous", "none"):
        c = build_controller(spec(ff))
        tau[ff] = np.array(c.step(0.0, q, qd, q, qd, np.zeros(model.n), [], c.param_vector())[0]).ravel()
    np.testing.assert_allclose(tau["rule"] - tau["viscous"], fc * np.sign(qd), atol=1e-9)
    np.testing.assert_allclose(tau["viscous"], tau["none"], atol=1e-12)      # no viscous friction to keep
    with pytest.raises(ConfigError, match="--friction-feedforward viscous: the paper arm"):
        build_controller(TuneSpec("ct", None, ("nominal",), friction_feedforward="viscous"))
    from fnnsmc_cg.cli.tune import AUTO_FRICTION, friction_choices
    assert friction_choices("auto", spec("rule")) == AUTO_FRICTION == ("rule",)
    assert friction_choices("auto", TuneSpec("pid", "tests/data/paper_arm.urdf", ("sine",))) == ("rule",)
    assert friction_choices("auto", TuneSpec("ct", None, ("nominal",))) == ("rule",)
    assert friction_choices("none", spec("rule")) == ("none",)
    with pytest.raises(ConfigError, match="only ct, fnnsmc have a friction feed-forward"):
        friction_choices("viscous", TuneSpec("pid", "tests/data/paper_arm.urdf", ("sine",)))


def test_friction_feedforward_bad_value_one_line_exit_2(tmp_path, capsys):
    out_file = tmp_path / "t.toml"
    with pytest.raises(SystemExit) as exc:
        cli.main(["tune", "--controller", "ct", "--friction-feedforward", "coulomb", "--out", str(out_file)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--friction-feedforward" in err and "coulomb" in err and err.count("\n") == 1, err
    assert not out_file.exists()
    with pytest.raises(ConfigError, match="--friction-feedforward: expected one of rule, measured, viscous, none, reference"):
        TuneSpec("ct", None, ("nominal",), friction_feedforward="auto")


def test_a_file_tuned_without_the_rule_feedforward_is_read_for_the_same_build_only(tmp_path, fnnsmc):
    """A file marked ``for.friction_feedforward = "viscous"`` builds that controller in the consumers
    (``params_file.build_options``) and is refused, in one line, by a controller built otherwise or
    on the paper arm (whose preset has no such choice)."""
    import dataclasses

    from fnnsmc_cg.params_file import build_options
    model = design_model(None)
    text = params_text(fnnsmc, "fnnsmc", model)
    assert "friction_feedforward" not in text and "compensation =" not in text     # the defaults: never written
    # params_text writes the build key from the controller's params (the file text as tune writes it)
    marked = params_text(dataclasses.replace(fnnsmc, params={**fnnsmc.params, "friction_ff": "viscous"}), "fnnsmc",
                         model)
    assert tomllib.loads(marked)["for"]["friction_feedforward"] == "viscous"
    assert "\nmodel_sha256 = " in marked.split("friction_feedforward")[0].split("\n[for]\n")[1]   # after the hash
    (tmp_path / "ok.toml").write_text(text)
    (tmp_path / "v.toml").write_text(marked)
    read_overrides(tmp_path / "ok.toml", fnnsmc, "fnnsmc", model)
    assert build_options(tmp_path / "ok.toml", "fnnsmc", None) == {}
    with pytest.raises(ConfigError, match="this run built 'rule'") as exc:
        read_overrides(tmp_path / "v.toml", fnnsmc, "fnnsmc", model)
    assert "\n" not in str(exc.value)
    with pytest.raises(ConfigError, match="not 'fnnsmc' on the paper arm"):
        build_options(tmp_path / "v.toml", "fnnsmc", None)
    with pytest.raises(ConfigError, match="applies to the rule's ct and fnnsmc"):
        build_options(tmp_path / "v.toml", "pid", "scara")
    assert build_options(tmp_path / "v.toml", "ct", "scara") == {"friction_ff": "viscous"}


@pytest.mark.slow
def test_simulate_builds_the_controller_a_marked_file_was_tuned_for(tmp_path):
    """``simulate --params`` and ``sweep --params`` with a file marked ``viscous`` run the controller
    built without the Coulomb feed-forward (SCARA CT): accepted, and the rule's build refuses the same file."""
    from fnnsmc_cg import presets
    from fnnsmc_cg.cli import main
    from fnnsmc_cg.params_file import design_model as dm
    arm = dm("scara")
    ctrl = presets.controller_for("ct", "scara", friction_ff="viscous")
    assert ctrl.params["friction_ff"] == "viscous"
    f = tmp_path / "v.toml"
    f.write_text(params_text(ctrl, "ct", arm))
    assert 'friction_feedforward = "viscous"' in f.read_text()
    assert main(["simulate", "--robot", "scara", "--controller", "ct", "--params", str(f), "--duration", "0.05",
                 "--no-log"]) in (0, 5)
    with pytest.raises(ConfigError, match="this run built 'rule'"):
        read_overrides(f, presets.controller_for("ct", "scara"), "ct", arm)
    # sweep builds it too (it refused such a file before)
    assert main(["sweep", "--robot", "scara", "--controller", "ct", "--params", str(f), "--runs", "1", "--duration",
                 "0.05", "--no-plot", "--out", str(tmp_path / "sw")]) == 0


def test_diagnosis_coupling_is_no_floor_for_a_law_with_M_R_terms():
    """Per-joint PD loops are a lower bound of a per-joint law's Ms (PID), not of the FNN-SMC / SMC, whose
    M_R Lambda e' is inertia-scaled (the Panda FNN-SMC: the PD floor is Ms 4.0, a 300 s tune reaches 1.88):
    for them a coupling verdict is ``coupling_law``, not structural.  Mutation: every other branch."""
    from fnnsmc_cg.tune.diagnose import classify
    common = dict(binds=True, friction_free_meets=False, scalar_fails=False, pd_fails=True)
    assert classify("pid", **common) == "coupling"
    assert classify("fnnsmc", **common) == "coupling_law" and classify("smc", **common) == "coupling_law"
    assert classify("fnnsmc", **{**common, "pd_fails": False}) == "controller"
    assert classify("fnnsmc", **{**common, "scalar_fails": True}) == "sampling"
    assert classify("ct", **{**common, "friction_free_meets": True}) == "friction"
    assert classify("fnnsmc", **{**common, "binds": False}) == "controller"


def test_diagnosis_sentence_of_a_controller_without_friction_feedforward():
    """A PID on an arm with friction has no friction feed-forward (``no_ff_friction`` None) but a
    friction-free comparison: the sentence says the latter (it raised TypeError before)."""
    import dataclasses
    from fnnsmc_cg.tune.diagnose import Diagnosis
    fields = {f.name: 0.0 for f in dataclasses.fields(Diagnosis)}
    fields.update(joint_Ms=0, joint_disk=0, crossover_Ts=(0.1,), nyquist_gain=(0.5,), scaled=False,
                  no_ff_friction=None, no_friction=(0.9, 1.5), structural=True, cause="friction")
    text = Diagnosis(**fields).sentence(2.0, 0.66)
    assert "without any friction Ms 1.5, disk margin 0.9" in text and "feed-forward Ms" not in text
    both = Diagnosis(**{**fields, "no_ff_friction": (0.4, 3.0)}).sentence(2.0, 0.66)
    assert "without the controller's friction feed-forward Ms 3, disk margin 0.4, without any friction Ms 1.5" in both


def test_chain_ks_raises_the_start_to_the_chains_bound(fnnsmc):
    """``--chain-ks``: the start's ``Ks`` raised to ``d_e + xi_0`` (the preset's 0.09 N m is below the
    bound 0.1 + d_e), so the search's box (a factor ``span`` around the start) contains it, and the
    start's ``lyapunov_Ks`` holds; without ``chain_ks`` the start is the preset's.  Mutation: a start left
    below the bound has ``lyapunov_Ks`` > 0."""
    from fnnsmc_cg.tune.constraints import lyapunov_constraints
    from fnnsmc_cg.tune.driver import chain_ks_start
    spec = TuneSpec("fnnsmc", None, ("nominal",), chain_ks=True, d_e=0.5)
    p = chain_ks_start(spec, fnnsmc, fnnsmc.p0)
    ks = [fnnsmc.param_index(f"Ks[{j}]") for j in range(fnnsmc.n)]
    assert np.all(p[ks] == pytest.approx(0.6)) and np.all(fnnsmc.p0[ks] < 0.6)
    assert lyapunov_constraints(spec, fnnsmc, p)["lyapunov_Ks"] <= 0 < lyapunov_constraints(spec, fnnsmc, fnnsmc.p0)["lyapunov_Ks"]
    other = np.delete(np.arange(len(p)), ks)
    assert np.array_equal(p[other], fnnsmc.p0[other])
    assert np.array_equal(chain_ks_start(TuneSpec("fnnsmc", None, ("nominal",), d_e=0.5), fnnsmc, fnnsmc.p0), fnnsmc.p0)


def test_chain_ks_widens_the_boundary_layer_with_the_raise():
    """With a boundary layer (``sgn="sat"``: a run-time ``phi``), the raised start keeps every joint's
    relay slope ``Ks_j / phi`` at most the start's: ``phi`` grows by the largest raise.  Mutation: ``phi``
    left alone makes the slope of the most raised joint steeper."""
    from fnnsmc_cg.presets import paper_fnnsmc
    from fnnsmc_cg.tune.driver import chain_ks_start
    ctrl = paper_fnnsmc(sgn="sat")
    spec = TuneSpec("fnnsmc", None, ("nominal",), chain_ks=True, d_e=0.5)
    ks = [ctrl.param_index(f"Ks[{j}]") for j in range(ctrl.n)]
    k = ctrl.param_index("phi")
    p = chain_ks_start(spec, ctrl, ctrl.p0)
    slope0, slope = ctrl.p0[ks] / ctrl.p0[k], p[ks] / p[k]
    assert np.all(slope <= slope0 * (1 + 1e-12)) and np.any(np.isclose(slope, slope0, rtol=1e-12))
    assert p[k] == pytest.approx(ctrl.p0[k] * float(np.max(0.6 / ctrl.p0[ks])), rel=1e-12)


@pytest.mark.slow
def test_relax_margins_phase_runs_under_the_starts_margins_and_is_judged_under_the_real_ones(monkeypatch):
    """``--relax-margins``: the paper preset fails only Ms (2.64 > 2); the first search runs with the
    bounds relaxed to the start's own margins (the preset feasible there), the second under the real
    ones, and the result is judged under the real ones (every point evaluated fails Ms <= 2, so the
    tune is infeasible). Mutations: the relaxed bounds left on, or the phase's best kept as the
    evaluator's best, make the result "feasible" with Ms 2.64."""
    from fnnsmc_cg.tune import driver
    seen = []

    def fake(evaluate, x0, lower, upper, **kw):
        seen.append(evaluate.margin_spec)
        evaluate(np.array([x0]))
        return {"iterations": 1}
    monkeypatch.setattr(driver, "cmaes", fake)
    spec = TuneSpec("fnnsmc", None, ("nominal",), duration=0.3, relax_margins=True)
    res = driver.tune(spec, budget=20, method="es", progress=False)
    assert len(seen) == 2 and seen[1] is None
    assert seen[0].ms_max == pytest.approx(2.64 * 1.02, rel=2e-3) and seen[0].disk_min < spec.disk_min
    assert "relaxed phase" in res.starts[0].note and "infeasible: Ms" in res.starts[0].note
    assert not res.feasible and res.best.worst[0] == "Ms"
    # without the option: no relaxed phase (restoration first, as before)
    seen.clear()
    res = driver.tune(dataclasses.replace(spec, relax_margins=False), budget=20, method="es", progress=False)
    assert seen == [None] and "relaxed" not in (res.starts[0].note or "")
