"""A parameter set as data (``--params FILE``, :mod:`fnnsmc_cg.params_file`): the file round-trips,
a file for another robot, controller or model is refused in one line, a simulation with the file
equals one with the same vector passed in the API, codegen's ``<name>_params_default`` carries the
file's values, and the reader never raises anything but ConfigError on a mutated file (hypothesis)."""
import re
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fnnsmc_cg import cli, params_file
from fnnsmc_cg.params_file import design_model, model_hash, params_text, read_params, write_params
from fnnsmc_cg.presets import controller_for
from symbolic.errors import ConfigError

FAST = settings(derandomize=True, database=None, deadline=None, max_examples=60,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def pid():
    return controller_for("pid", None), design_model(None)


@pytest.fixture(scope="module")
def fnnsmc():
    return controller_for("fnnsmc", None), design_model(None)


def test_round_trip_defaults_and_edited(tmp_path, fnnsmc):
    ctrl, model = fnnsmc
    path = write_params(tmp_path / "f.toml", ctrl, "fnnsmc", model)
    assert np.array_equal(read_params(path, ctrl, "fnnsmc", model), ctrl.p0)
    # every value, to the last bit (repr of a double round-trips), inf included
    p = ctrl.param_vector(Kp=[61.234567890123, 0.1 + 0.2], Ts=0.0007)
    write_params(path, ctrl, "fnnsmc", model, p)
    back = read_params(path, ctrl, "fnnsmc", model)
    assert back.tobytes() == p.tobytes()
    doc = tomllib.loads(path.read_text())
    assert doc["for"]["controller"] == "fnnsmc" and doc["for"]["kind"] == "fnnsmc"
    assert doc["for"]["joints"] == ["joint1", "joint2"] and doc["for"]["model_sha256"] == model_hash(model)
    assert doc["params"]["Kp"]["unit"] == ctrl.param_meanings["Kp"][1]
    assert doc["params"]["Ts"]["value"] == 0.0007          # a scalar parameter is a number, not a list
    assert set(doc["params"]) == set(ctrl.param_groups())


@pytest.mark.slow
def test_model_hash_deterministic_and_sensitive():
    a, b = design_model("paper"), design_model("paper")
    assert model_hash(a) == model_hash(b) == model_hash(design_model("paper_payload"))  # presets are for the paper arm
    assert model_hash(design_model("puma560")) != model_hash(a)


def test_missing_group_keeps_default(tmp_path, pid):
    ctrl, model = pid
    text = params_text(ctrl, "pid", model)
    kept = re.sub(r"\[params\.Ki\]\nvalue = [^\n]*\nunit = [^\n]*\nmeaning = [^\n]*\n", "", text)
    assert kept != text
    (tmp_path / "p.toml").write_text(kept.replace("value = [70.0, 50.0]", "value = [90.0, 40.0]"))
    p = read_params(tmp_path / "p.toml", ctrl, "pid", model)
    assert np.array_equal(p, ctrl.param_vector(Kp=[90.0, 40.0]))


def _edit(text, old, new):
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.parametrize("old, new, message", [
    ('controller = "pid"', 'controller = "ct"', "another controller: for.controller = 'ct'"),
    ('kind = "pid"', 'kind = "af"', "another kind"),
    ('robot = "paper_arm"', 'robot = "ur5"', "another robot"),
    ('joints = ["joint1", "joint2"]', 'joints = ["a", "b"]', "another joints"),
    ("model_sha256 = \"", "model_sha256 = \"0", "another model of paper_arm"),
    ("[params.Kp]", "[params.Kq]", "unknown parameter 'Kq'"),
    ("value = [70.0, 50.0]", "value = [70.0, 50.0, 1.0]", "expected a list of 2 numbers"),
    ("value = [70.0, 50.0]", "value = [-70.0, 50.0]", "outside its valid range"),
    ("value = [70.0, 50.0]", 'value = ["70", 50.0]', "expected a list of 2 numbers"),
    ('unit = "N m/rad"', 'unit = "N m/deg"', "the controller's is 'N m/rad'"),
    ("\n[for]\n", "\nextra = 1\n[for]\n", "unknown key 'extra'"),
    ("[params.Kp]\n", "[params.Kp]\nscale = 2\n", "unknown key params.Kp.scale"),
    ('kind = "pid"\n', "", "for.kind is missing"),
    ("[params.Ts]\nvalue = 0.001", "[params.Ts]\nvalue = [0.001]", "expected a number"),
    ("\n[for]\n", "\n[for\n", "not a TOML file"),
])
def test_refused_in_one_line(tmp_path, pid, old, new, message):
    ctrl, model = pid
    path = tmp_path / "p.toml"
    path.write_text(_edit(params_text(ctrl, "pid", model), old, new))
    with pytest.raises(ConfigError) as err:
        read_params(path, ctrl, "pid", model)
    text = str(err.value)
    assert text.startswith(f"--params {path}: ") and "\n" not in text
    assert message in text


def test_refused_for_another_robot_and_edited_model(tmp_path, pid):
    ctrl, model = pid
    path = write_params(tmp_path / "p.toml", ctrl, "pid", model)
    puma = design_model("puma560")
    with pytest.raises(ConfigError, match="another robot"):
        read_params(path, controller_for("pid", "puma560"), "pid", puma)
    # the same name and joints, other dynamics (an edited robot file): only the model hash tells
    import pathlib
    src = (pathlib.Path(__file__).parent / "data" / "stiff_wrist.toml").read_text()
    arm = tmp_path / "arm.toml"
    arm.write_text(src)
    ctrl2 = controller_for("pid", str(arm))
    path2 = write_params(tmp_path / "arm_pid.toml", ctrl2, "pid", design_model(str(arm)))
    arm.write_text(_edit(src, "mass = 2.0", "mass = 2.5"))
    edited = design_model(str(arm))
    with pytest.raises(ConfigError, match=r"another model of stiff_wrist \(its dynamics were edited since\)"):
        read_params(path2, ctrl2, "pid", edited)
    arm.write_text(src)   # restored: accepted again
    assert read_params(path2, ctrl2, "pid", design_model(str(arm))).shape == ctrl2.p0.shape


def test_Ts_overrides_the_file(tmp_path, pid):
    ctrl, model = pid
    path = write_params(tmp_path / "p.toml", ctrl, "pid", model, ctrl.param_vector(Ts=0.002, Kp=80.0))
    args = type("A", (), {"params": str(path)})()
    p = cli.file_params(args, ctrl, "pid", None, 0.0005)
    assert np.array_equal(p, ctrl.param_vector(Ts=0.0005, Kp=80.0))
    assert np.array_equal(cli.file_params(args, ctrl, "pid", "paper_payload", None), ctrl.param_vector(Ts=0.002, Kp=80.0))
    assert cli.file_params(type("A", (), {"params": None})(), ctrl, "pid", None, None) is None


@pytest.mark.slow
def test_simulate_with_file_equals_api(tmp_path, pid, capsys):
    import json

    from fnnsmc_cg.scenarios import get_scenario
    from fnnsmc_cg.sim import simulate as simulation
    from fnnsmc_cg.sim.metrics import compute_metrics
    ctrl, model = pid
    p = ctrl.param_vector(Kp=[95.0, 35.0], Kd=[3.0, 2.5])
    path = write_params(tmp_path / "p.toml", ctrl, "pid", model, p)
    out = tmp_path / "s.json"
    rc = cli.main(["simulate", "--controller", "pid", "--params", str(path), "--backend", "vm", "--duration", "0.2",
                   "--json", str(out)])
    assert rc == 0
    api = simulation.simulate(ctrl, get_scenario("nominal"), backend="vm", duration=0.2, params=p)
    assert json.loads(out.read_text())["metrics"]["rms_error"] == pytest.approx(
        list(compute_metrics(api).rms_error), rel=0, abs=0)
    default = simulation.simulate(ctrl, get_scenario("nominal"), backend="vm", duration=0.2)
    assert list(compute_metrics(default).rms_error) != list(compute_metrics(api).rms_error)


@pytest.mark.slow
def test_sweep_with_file_equals_api(tmp_path, pid, capsys):
    import csv

    from fnnsmc_cg.scenarios import get_scenario
    from fnnsmc_cg.sim import simulate as simulation
    from fnnsmc_cg.sim.metrics import compute_metrics
    ctrl, model = pid
    p = ctrl.param_vector(Kp=[95.0, 35.0])
    path = write_params(tmp_path / "p.toml", ctrl, "pid", model, p)
    rc = cli.main(["sweep", "--controller", "pid", "--controller", "ct", "--params", str(path), "--runs", "1",
                   "--duration", "0.2", "--workers", "1", "--no-plot", "--out", str(tmp_path / "sw")])
    assert rc == 0
    rows = {r["controller"]: r for r in csv.DictReader((tmp_path / "sw" / "sweep.csv").open())}
    api = compute_metrics(simulation.simulate(ctrl, get_scenario("nominal"), backend="vm", duration=0.2, params=p))
    default = compute_metrics(simulation.simulate(ctrl, get_scenario("nominal"), backend="vm", duration=0.2))
    got = [float(rows["pid"][f"rms_error[{j}]"]) for j in range(2)]
    assert got == pytest.approx(list(api.rms_error), rel=1e-9)
    assert got != pytest.approx(list(default.rms_error), rel=1e-6)


def test_codegen_header_carries_the_file(tmp_path, pid):
    from fnnsmc_cg.export import build_bundle
    ctrl, model = pid
    text = _edit(params_text(ctrl, "pid", model), "value = [70.0, 50.0]", "value = [90.0, 40.0]")
    (tmp_path / "p.toml").write_text(text)
    bundle = build_bundle("pid", params=tmp_path / "p.toml")
    header = bundle.files[f"{bundle.controller}.h"]
    assert re.search(r"Kp\[0\] \.\. Kp\[1\]: [^\n]*default 90\.0, 40\.0 \*/", header)
    assert "--params p.toml" in header
    default = build_bundle("pid")
    assert bundle.files["verification.json"] != default.files["verification.json"]  # the file's values verified


@pytest.mark.parametrize("argv, message", [
    (["simulate", "--controller", "fnnsmc", "--params", "PID"], "another controller"),
    pytest.param(["linearize", "--controller", "fnnsmc", "--params", "PID"], "another controller",
                 marks=pytest.mark.slow),   # imports python-control (~3 s)
    (["check", "--params", "PID"], "--params: needs --controller"),
    (["codegen", "--params", "PID", "--out", "OUT"], "--params: goes with --preset or --robot"),
    (["codegen", "--preset", "paper", "--params", "PID", "--out", "OUT"], "another controller"),
    (["simulate", "--controller", "pid", "--params", "MISSING"], "cannot read it"),
    (["params", "--controller", "pid", "--out", "OUT.json"], "--out"),
    (["sweep", "--controller", "ct", "--params", "PID", "--runs", "1", "--out", "OUT"],
     "the file is for the controller 'pid', not one of the sweep's --controller (ct)"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path, pid, capsys, argv, message):
    ctrl, model = pid
    pid_file = write_params(tmp_path / "pid.toml", ctrl, "pid", model)
    subs = {"PID": str(pid_file), "OUT": str(tmp_path / "out"), "MISSING": str(tmp_path / "none.toml"),
            "OUT.json": str(tmp_path / "out.json")}
    rc = cli.main([subs.get(a, a) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and message in err, err


def test_params_command_writes_what_it_reads(tmp_path, capsys):
    out = tmp_path / "f.toml"
    assert cli.main(["params", "--controller", "pid", "--Ts", "0.002", "--out", str(out)]) == 0
    ctrl, model = controller_for("pid", None), design_model(None)
    assert np.array_equal(read_params(out, ctrl, "pid", model), ctrl.param_vector(Ts=0.002))
    # fed back (the values to start from) and rewritten: the same file
    again = tmp_path / "g.toml"
    assert cli.main(["params", "--controller", "pid", "--params", str(out), "--out", str(again)]) == 0
    assert again.read_text() == out.read_text()


# -- hypothesis: a mutated file is a vector or one ConfigError line, never another exception ----------

_KEYS = st.sampled_from(["for", "params", "controller", "kind", "robot", "joints", "model_sha256", "value", "unit",
                         "meaning", "Kp", "Ki", "Ts", "tau_max", "Kq", "", "for.robot", "params.Kp"])
_VALUES = st.one_of(st.none(), st.booleans(), st.integers(-10, 10), st.floats(allow_nan=True),
                    st.text(max_size=5), st.lists(st.floats(-100, 100), max_size=4),
                    st.dictionaries(st.sampled_from(["value", "unit", "x"]), st.integers(0, 3), max_size=2))


def _toml(doc) -> str:
    """A minimal TOML writer for the fuzzed document (None values dropped: TOML has no null)."""
    import json

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return "nan" if v != v else ("inf" if v == float("inf") else "-inf" if v == float("-inf") else repr(v))
        if isinstance(v, (int,)):
            return str(v)
        if isinstance(v, str):
            return json.dumps(v, ensure_ascii=False)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(k)} = {val(x)}" for k, x in v.items() if x is not None) + "}"
        raise TypeError(v)
    return "\n".join(f"{json.dumps(k)} = {val(v)}" for k, v in doc.items() if v is not None) + "\n"


@FAST
@given(ops=st.lists(st.tuples(st.sampled_from(["del", "set"]), st.sampled_from(["top", "for", "group", "entry"]),
                              st.integers(0, 40), _KEYS, _VALUES, st.booleans()), min_size=1, max_size=4))
@pytest.mark.slow
def test_fuzzed_keys_one_error_or_a_vector(tmp_path_factory, pid, ops):
    ctrl, model = pid
    doc = tomllib.loads(params_text(ctrl, "pid", model))
    for op, where, i, extra, value, existing in ops:
        groups = doc.get("params") if isinstance(doc.get("params"), dict) else {}
        entry = list(groups.values())[i % len(groups)] if groups else None
        table = {"top": doc, "for": doc.get("for"), "group": groups, "entry": entry}[where]
        if not isinstance(table, dict):
            continue
        # an existing key (deleted or given another value) or one of the extra names
        key = sorted(table)[i % len(table)] if existing and table else extra
        if op == "del":
            table.pop(key, None)
        else:
            table[key] = value
    path = tmp_path_factory.mktemp("fz") / "p.toml"
    path.write_text(_toml(doc))
    try:
        p = read_params(path, ctrl, "pid", model)
    except ConfigError as err:
        assert "\n" not in str(err) and str(err).startswith(f"--params {path}: ")
    else:
        assert p.shape == ctrl.p0.shape
        ctrl.check_params(p)


@pytest.mark.slow
def test_check_chain_uses_the_files_gains(tmp_path, fnnsmc):
    """``check --controller fnnsmc --params FILE``: the Lyapunov chain is that of the file's gains, not
    the preset's (it ran the preset's: the paper preset's Ks = 0.09 fails (27)'s d_e + xi_0 = 0.81,
    a file with Ks = 1 N m meets it). Mutation: the chain built from the builder's record
    (``ctrl.params``) instead of the run-time defaults fails."""
    from fnnsmc_cg import checks
    from fnnsmc_cg.cli import build_parser
    from fnnsmc_cg.cli.check import _prepare_chain
    ctrl, model = fnnsmc
    f = write_params(tmp_path / "ks.toml", ctrl, "fnnsmc", model, ctrl.param_vector(Ks=[1.0, 1.0]))
    figures = {}
    for label, extra in (("preset", []), ("file", ["--params", str(f)])):
        args = build_parser().parse_args(["check", "--controller", "fnnsmc", "--samples", "20", *extra])
        setup = _prepare_chain(args, "paper")
        res = {r.name: r for r in checks.run_chain(setup, 20)}
        figures[label] = (res["lyapunov_paper:gain_condition"].holds, res["lyapunov_paper:gain_condition"].figures)
    assert figures["preset"][0] is False and figures["preset"][1]["Ks_min"] == pytest.approx(0.09)
    assert figures["file"][0] is True and figures["file"][1]["Ks_min"] == pytest.approx(1.0)
