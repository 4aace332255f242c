"""The build keys of a parameter file (``[for]`` friction_feedforward and compensation,
:data:`fnnsmc_cg.params_file.BUILD_KEYS`): ``params_text`` writes them from the controller's params
(the defaults never), every consumer builds the controller the file names (``build_options``: simulate,
check, linearize, codegen, and sweep), a controller built otherwise refuses the file in one line, and
``tune --compensation`` searches the built choices (``auto``: every pair with the friction choices)."""
import csv
import dataclasses
import tomllib

import numpy as np
import pytest

from fnnsmc_cg import cli
from fnnsmc_cg.params_file import build_choices, build_options, design_model, params_text, read_overrides
from fnnsmc_cg.presets import controller_for
from fnnsmc_cg.tune import TuneSpec
from symbolic.errors import ConfigError


@pytest.fixture(scope="module")
def fnnsmc():
    return controller_for("fnnsmc", None)


def _full(ctrl):
    """``ctrl`` as if built with the full compensation (only its record: what the file writer reads)."""
    return dataclasses.replace(ctrl, params={**ctrl.params, "compensation": "full"})


def test_params_text_writes_the_compensation_of_a_full_build_only(tmp_path, fnnsmc):
    model = design_model(None)
    text = params_text(fnnsmc, "fnnsmc", model)
    assert fnnsmc.params["compensation"] == "paper" and "compensation =" not in text    # the default: not written
    assert build_choices(fnnsmc) == {}
    full = params_text(_full(fnnsmc), "fnnsmc", model)
    assert tomllib.loads(full)["for"]["compensation"] == "full"
    assert build_choices(_full(fnnsmc)) == {"compensation": "full"}
    both = dataclasses.replace(fnnsmc, params={**fnnsmc.params, "compensation": "full", "friction_ff": "none"})
    assert list(build_choices(both)) == ["friction_feedforward", "compensation"]        # BUILD_KEYS order
    with pytest.raises(ConfigError, match="records compensation = 'half'"):
        build_choices(dataclasses.replace(fnnsmc, params={**fnnsmc.params, "compensation": "half"}))
    # read back: the controller built the file's way accepts it, the paper build refuses it in one line
    (tmp_path / "full.toml").write_text(full)
    read_overrides(tmp_path / "full.toml", _full(fnnsmc), "fnnsmc", model)
    with pytest.raises(ConfigError, match=r"for.compensation = 'full', this run built 'paper'") as exc:
        read_overrides(tmp_path / "full.toml", fnnsmc, "fnnsmc", model)
    assert "\n" not in str(exc.value)
    with pytest.raises(ConfigError, match=r"for.compensation = 'paper', this run built 'full'"):
        (tmp_path / "paper.toml").write_text(text)
        read_overrides(tmp_path / "paper.toml", _full(fnnsmc), "fnnsmc", model)


def test_build_options_of_a_compensation_file(tmp_path, fnnsmc):
    model = design_model(None)
    f = tmp_path / "full.toml"
    f.write_text(params_text(_full(fnnsmc), "fnnsmc", model))
    assert build_options(f, "fnnsmc", None) == {"compensation": "full"}       # the paper's presets have the choice
    assert build_options(f, "smc", "scara") == {"compensation": "full"}
    with pytest.raises(ConfigError, match="for.compensation = 'full' applies to fnnsmc and smc, not 'ct'"):
        build_options(f, "ct", "scara")
    bad = tmp_path / "bad.toml"
    bad.write_text(f.read_text().replace('compensation = "full"', 'compensation = "half"'))
    with pytest.raises(ConfigError, match="for.compensation: expected one of paper, full, got 'half'"):
        build_options(bad, "fnnsmc", None)


def test_check_compensation_against_the_file_one_line_exit_2(tmp_path, fnnsmc, capsys):
    f = tmp_path / "full.toml"
    f.write_text(params_text(_full(fnnsmc), "fnnsmc", design_model(None)))
    rc = cli.main(["check", "--controller", "fnnsmc", "--compensation", "paper", "--params", str(f)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "for.compensation = 'full'" in err, err


@pytest.mark.slow
def test_simulate_and_sweep_build_the_full_compensation_a_file_names(tmp_path):
    """simulate and sweep with a ``for.compensation = "full"`` file run the full-compensation
    controller (the file's values): their RMS equals the API's on that build and differs from the
    paper build's with the same values."""
    import json

    from fnnsmc_cg.scenarios import get_scenario
    from fnnsmc_cg.sim import simulate as simulation
    from fnnsmc_cg.sim.metrics import compute_metrics
    full = controller_for("fnnsmc", None, compensation="full")
    assert full.params["compensation"] == "full"
    p = full.param_vector(Kp=[70.0, 45.0])
    f = tmp_path / "full.toml"
    f.write_text(params_text(full, "fnnsmc", design_model(None), p))
    out = tmp_path / "s.json"
    assert cli.main(["simulate", "--controller", "fnnsmc", "--params", str(f), "--backend", "vm", "--duration", "0.2",
                     "--json", str(out), "--no-log"]) == 0
    sc = get_scenario("nominal")
    want = list(compute_metrics(simulation.simulate(full, sc, backend="vm", duration=0.2, params=p)).rms_error)
    paper = controller_for("fnnsmc", None)
    other = list(compute_metrics(simulation.simulate(paper, sc, backend="vm", duration=0.2, params=p)).rms_error)
    assert json.loads(out.read_text())["metrics"]["rms_error"] == pytest.approx(want, rel=1e-12)
    assert want != pytest.approx(other, rel=1e-3)
    rc = cli.main(["sweep", "--controller", "fnnsmc", "--params", str(f), "--runs", "1", "--duration", "0.2",
                   "--workers", "1", "--no-plot", "--out", str(tmp_path / "sw")])
    assert rc == 0
    row = next(csv.DictReader((tmp_path / "sw" / "sweep.csv").open()))
    got = [float(row[f"rms_error[{j}]"]) for j in range(2)]
    assert got == pytest.approx(want, rel=1e-6) and got != pytest.approx(other, rel=1e-3)
    settings = json.loads((tmp_path / "sw" / "summary.json").read_text())["settings"]
    assert settings["build"] == [["fnnsmc", [["compensation", "full"]]]]


def test_sweep_spec_build_options():
    from fnnsmc_cg.sim.sweep import SweepSpec
    spec = SweepSpec(controllers=("fnnsmc", "pid"), build=(("fnnsmc", (("compensation", "full"),)),))
    assert spec.build_options("fnnsmc") == {"compensation": "full"} and spec.build_options("pid") == {}
    assert SweepSpec(controllers=("ct",), build={"ct": {"friction_ff": "viscous"}}).build == \
        (("ct", (("friction_ff", "viscous"),)),)
    assert SweepSpec(controllers=("ct",), build=(("ct", ()),)).build == ()          # the default build: nothing
    with pytest.raises(ConfigError, match="build: 'ct' is not one of the sweep's controllers"):
        SweepSpec(controllers=("pid",), build=(("ct", (("friction_ff", "viscous"),)),))
    with pytest.raises(ConfigError, match="build: expected"):
        SweepSpec(controllers=("pid",), build=(("pid",),))


# -- tune --compensation ----------------------------------------------------------------------------
def test_tune_build_choices_pair_compensation_and_friction():
    from fnnsmc_cg.cli.tune import AUTO_COMPENSATION, build_choices as tune_choices, compensation_choices
    scara = lambda c: TuneSpec(c, "scara", ("sine",))          # noqa: E731 - SCARA: Coulomb friction
    assert AUTO_COMPENSATION == ("paper", "full")
    assert tune_choices("auto", "auto", scara("fnnsmc")) == (("paper", "rule"), ("full", "rule"))
    assert tune_choices("auto", "viscous", scara("fnnsmc")) == (("paper", "viscous"), ("full", "viscous"))
    assert tune_choices("full", "rule", scara("fnnsmc")) == (("full", "rule"),)
    assert tune_choices("auto", "rule", scara("smc")) == (("paper", "rule"), ("full", "rule"))
    assert compensation_choices("auto", scara("ct")) == ("paper",)             # no compensation to choose
    assert compensation_choices("auto", TuneSpec("fnnsmc", None, ("nominal",))) == AUTO_COMPENSATION
    with pytest.raises(ConfigError, match="--compensation full: only fnnsmc, smc have a model compensation"):
        compensation_choices("full", scara("pid"))
    with pytest.raises(ConfigError, match="--compensation: expected one of paper, full, auto"):
        compensation_choices("half", scara("fnnsmc"))
    with pytest.raises(ConfigError, match="--compensation: expected one of paper, full"):
        TuneSpec("fnnsmc", None, ("nominal",), compensation="auto")


def test_tune_compensation_bad_input_one_line_exit_2(tmp_path, capsys):
    out_file = tmp_path / "t.toml"
    rc = cli.main(["tune", "--controller", "pid", "--robot", "scara", "--compensation", "full", "--out", str(out_file)])
    err = capsys.readouterr().err
    assert rc == 2 and "--compensation full" in err and err.count("\n") == 1, err
    assert not out_file.exists()


@pytest.mark.slow
def test_tune_builds_the_full_compensation():
    from fnnsmc_cg.tune.problem import build_controller
    paper = build_controller(TuneSpec("fnnsmc", None, ("nominal",)))
    full = build_controller(TuneSpec("fnnsmc", None, ("nominal",), compensation="full"))
    assert (paper.params["compensation"], full.params["compensation"]) == ("paper", "full")
    q, qd, qdd = np.array([0.3, -0.2]), np.array([0.1, 0.4]), np.zeros(2)
    step = lambda c: np.array(c.step(0.0, q, qd, q, qd, qdd, c.x0, c.p0)[0]).ravel()  # noqa: E731
    assert not np.allclose(step(paper), step(full))        # zero error: the nominal terms differ


@pytest.mark.slow
def test_tune_full_compensation_writes_the_key_and_verifies_its_own_chain(tmp_path, capsys):
    """``tune --compensation full`` (paper arm, tiny budget): the file says ``for.compensation =
    "full"``, its verification ran the full compensation's chain, and simulate builds it from the file."""
    out_file = tmp_path / "t.toml"
    code = cli.main(["tune", "--controller", "fnnsmc", "--compensation", "full", "--duration", "0.5", "--budget", "1",
                     "--method", "es", "--disk-min", "0.4", "--ms-max", "3", "--out", str(out_file)])
    err = capsys.readouterr().err
    assert code in (0, 4), err
    doc = tomllib.loads(out_file.read_text())
    assert doc["for"]["compensation"] == "full" and doc["tune"]["compensation"] == "full"
    assert [t["compensation"] for t in doc["tune"]["friction_feedforward_tried"]] == ["full"]
    names = {c["name"] for c in doc["verification"]["checks"]}
    assert "lyapunov_full:gain_condition" in names and not any(n.startswith("lyapunov_paper") for n in names)
    assert cli.main(["simulate", "--controller", "fnnsmc", "--params", str(out_file), "--backend", "vm",
                     "--duration", "0.05", "--no-log"]) in (0, 5)
    assert cli.main(["simulate", "--controller", "smc", "--params", str(out_file), "--duration", "0.05"]) == 2


@pytest.mark.slow
def test_tune_starts_from_a_file_of_any_searched_build(tmp_path):
    """``tune --compensation auto --params FILE`` with a file tuned with full: its values are the start
    (read against the full build); ``--compensation paper`` refuses the same file in one line."""
    import argparse

    from fnnsmc_cg.cli.tune import build_choices as tune_choices, start_params
    from fnnsmc_cg.tune.problem import build_controller
    full = controller_for("fnnsmc", None, compensation="full")
    p = full.param_vector(Kp=[70.0, 45.0])
    f = tmp_path / "full.toml"
    f.write_text(params_text(full, "fnnsmc", design_model(None), p))
    args = argparse.Namespace(params=str(f), controller="fnnsmc", compensation="auto", friction_feedforward="auto")
    spec = TuneSpec("fnnsmc", None, ("nominal",))
    choices = tune_choices("auto", "auto", spec)
    assert choices == (("paper", "rule"), ("full", "rule"))
    paper = build_controller(spec)
    np.testing.assert_array_equal(start_params(args, spec, choices, paper, None, None), p)
    with pytest.raises(ConfigError, match="this run built 'paper'"):
        start_params(args, spec, tune_choices("paper", "auto", spec), paper, None, None)


@pytest.mark.slow
def test_params_command_rewrites_a_file_of_another_build(tmp_path, fnnsmc):
    """``params --params FILE`` builds the controller the file is for (before: it built the paper law and
    refused a ``for.compensation = "full"`` file); the rewritten file keeps the build key."""
    f = tmp_path / "full.toml"
    f.write_text(params_text(_full(fnnsmc), "fnnsmc", design_model(None)))
    out = tmp_path / "again.toml"
    assert cli.main(["params", "--controller", "fnnsmc", "--params", str(f), "--out", str(out)]) == 0
    assert tomllib.loads(out.read_text())["for"]["compensation"] == "full"
