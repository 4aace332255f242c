"""fnnsmc-cg sweep: --param dimensions, grid cells, ablations on their base's loop, paired statistics."""
import csv
import json
import math

import numpy as np
import pytest

from fnnsmc_cg import presets
from fnnsmc_cg.cli import main
from fnnsmc_cg.sim.sweep import (SweepResult, SweepSpec, check_dimensions, draw_dims, draw_run, paired_stats,
                                 paired_table, parse_dimension, payload_bands, random_inputs, run_sweep)
from symbolic.errors import ConfigError

#: Short runs (the compiled loop does not depend on the length).
DURATION = 0.3


def test_dimension_forms():
    d = parse_dimension("Theta_w=1:1e4:log")
    assert (d.name, d.lo, d.hi, d.log, d.grid) == ("Theta_w", 1.0, 1e4, True, False)
    assert parse_dimension("Theta_w=10:1e4:log:4").levels == (10.0, 100.0, 1000.0, 10000.0)
    assert parse_dimension("Kp[1]=20:80:4").levels == (20.0, 40.0, 60.0, 80.0)
    assert parse_dimension("P=0,500,1000").levels == (0.0, 500.0, 1000.0)
    assert parse_dimension("tau_max=2000,inf").levels == (2000.0, math.inf)
    assert parse_dimension("Ks=0").levels == (0.0,)
    assert parse_dimension("sensing.encoder=1024,4096").effect
    # log-uniform draws: the median of many lies near the geometric middle, not the arithmetic one
    v = np.array([d.value(u) for u in np.linspace(0, 1, 101)])
    assert v.min() == pytest.approx(1.0) and v.max() == pytest.approx(1e4) and np.median(v) == pytest.approx(100.0)
    assert parse_dimension("Kp=20:80").value(0.5) == 50.0


@pytest.mark.parametrize("text, match", [
    ("Theta_w", "expected NAME=LO:HI"),
    ("Theta w=1:2", "expected NAME"),
    ("Ts=1,2", "use --Ts"),
    ("sensing.encoder=1:10", "cannot be drawn per run; give levels"),
    ("sensing.foo=1,2", "unknown effect key; expected one of sensing.encoder"),
    ("Theta_w=0:10:log", "log spacing needs LO > 0"),
    ("Theta_w=5:1", "expected LO <= HI"),
    ("Theta_w=1:2:0", "expected 1 to 100 levels"),
    ("Theta_w=1:2:3:4", "expected LO:HI, LO:HI:log"),
    ("Theta_w=1:inf", "expected a finite range"),
    ("P=1,1", "expected distinct levels"),
    ("P=a,b", "expected LO:HI"),
])
def test_dimension_rejects(text, match):
    with pytest.raises(ConfigError, match=match):
        parse_dimension(text)


def test_cells_are_crossed_and_effect_cells_share_a_loop_spec():
    spec = SweepSpec(("fnnsmc",), runs=3, dims=("Theta_w=10,100", "sensing.delay=0,1,2", "Kp=20:80"))
    assert spec.n_cells == 6 and spec.total_runs == 18 and [d.name for d in spec.random_dims] == ["Kp"]
    assert spec.cell_values(0) == {"Theta_w": 10.0, "sensing.delay": 0.0}
    assert spec.cell_values(4) == {"Theta_w": 100.0, "sensing.delay": 1.0}     # the last dimension fastest
    assert spec.cell_spec(1).effects == (("sensing", "delay", 1),)
    assert spec.cell_spec(1) == spec.cell_spec(4) != spec.cell_spec(2)        # Theta_w does not choose the loop
    with pytest.raises(ConfigError, match="sweep dimensions need --plant toolkit"):
        SweepSpec(("fnnsmc",), runs=3, plant="mujoco", dims=("Theta_w=10,100",))
    with pytest.raises(ConfigError, match="given more than once"):
        SweepSpec(("fnnsmc",), runs=3, dims=("P=0,1", "P=2,3"))
    with pytest.raises(ConfigError, match="compiled loops per controller"):
        SweepSpec(("fnnsmc",), runs=3, dims=("sensing.delay=0:9:10", "actuation.delay=0:9:10"))
    with pytest.raises(ConfigError, match="reference: expected one of the sweep's controllers"):
        SweepSpec(("fnnsmc",), runs=3, reference="pid")
    with pytest.raises(ConfigError, match="bands: expected two or more finite, increasing"):
        SweepSpec(("fnnsmc",), runs=3, bands=(2.0, 1.0))


def test_random_dimensions_depend_on_seed_and_run_only_and_leave_the_payload_draws_alone():
    spec = SweepSpec(("fnnsmc",), runs=40, payload=(0.0, 4.0), seed=5, dims=("Theta_w=10:1e4:log", "Kp=20:80"))
    plain = SweepSpec(("fnnsmc",), runs=40, payload=(0.0, 4.0), seed=5)
    vals = [draw_dims(spec, r) for r in range(40)]
    tw = np.array([v["Theta_w"] for v in vals])
    assert tw.min() >= 10 and tw.max() <= 1e4 and np.ptp(np.log10(tw)) > 2
    assert draw_dims(spec, 17) == vals[17] and draw_dims(SweepSpec(("fnnsmc",), runs=40, seed=6,
                                                                  dims=spec.dims), 17) != vals[17]
    np.testing.assert_array_equal(draw_run(spec, 9, (0, 1, 1), (0.1, -0.1))[0],
                                  draw_run(plain, 9, (0, 1, 1), (0.1, -0.1))[0])   # adding a dimension moves no payload


@pytest.mark.slow
def test_ablations_are_settings_on_the_base_step():
    base = presets.get_controller("fnnsmc")
    for name, group, value in (("fnnsmc_no_integral", "P", 0.0), ("fnnsmc_no_switching", "Ks", 0.0)):
        ab = presets.get_controller(name)
        assert presets.ablation_of(name)[0] == "fnnsmc"
        assert ab.step.serialize() == base.step.serialize()    # the same step: nothing rebuilt
        p = dict(zip(ab.param_names, ab.p0))
        assert p[f"{group}[0]"] == p[f"{group}[1]"] == value
        changed = [k for k, a, b in zip(ab.param_names, ab.p0, base.p0) if a != b]
        assert changed == [f"{group}[0]", f"{group}[1]"]
    nr = presets.get_controller("fnnsmc_no_robust")
    assert presets.ablation_of("fnnsmc_no_robust") == ("fnnsmc_no_robust", ())
    assert dict(zip(nr.param_names, nr.p0))["robust_gain"] == 0.0 and "robust_gain" not in base.param_names
    assert presets.ablation_of("pid") == ("pid", ())
    assert "fnnsmc_no_integral" in presets.ABLATION_NAMES and "fnnsmc_no_integral" not in presets.CONTROLLER_NAMES


@pytest.mark.slow
def test_check_dimensions_names_the_valid_parameters_and_the_ranges():
    spec = SweepSpec(("fnnsmc", "pid"), runs=2, dims=("Theta_w=10,1e4", "Kd=100:600", "sensing.encoder=4096"))
    assert check_dimensions(spec) == {"Theta_w": ["fnnsmc"], "Kd": ["pid"], "sensing.encoder": ["fnnsmc", "pid"]}
    with pytest.raises(ConfigError, match=r"--param Thetaw: not a run-time parameter of fnnsmc, pid; valid: Lambda, "
                                          r"Lambda\[0\].*Theta_w.*Ki.*or an effect sensing.encoder"):
        check_dimensions(SweepSpec(("fnnsmc", "pid"), runs=2, dims=("Thetaw=1:2",)))
    with pytest.raises(ConfigError, match=r"--param Theta_w: 1e\+12 is outside the range of Theta_w of fnnsmc"):
        check_dimensions(SweepSpec(("fnnsmc",), runs=2, dims=("Theta_w=1:1e12",)))
    with pytest.raises(ConfigError, match=r"--param Kp: 0 is outside the range of Kp\[0\] of fnnsmc: \(0"):
        check_dimensions(SweepSpec(("fnnsmc",), runs=2, dims=("Kp=0,10",)))       # Kp > 0: an open bound
    with pytest.raises(ConfigError, match=r"--param sensing.delay=-1: expected a number >= 0"):
        check_dimensions(SweepSpec(("fnnsmc",), runs=2, dims=("sensing.delay=-1,2",)))


def _result(a, r, payload, **spec_kw):
    """A SweepResult of two controllers from given per-run RMS errors (one joint), no simulation."""
    spec = SweepSpec(("ref", "a"), runs=len(payload), payload=(0.0, 4.0), **spec_kw)
    kept = {"ref": {"payload": np.asarray(payload, float), "rms_error[0]": np.asarray(r, float)},
            "a": {"payload": np.asarray(payload, float), "rms_error[0]": np.asarray(a, float)}}
    return SweepResult(spec=spec, table={}, csv_path=None, json_path=None, plot_path=None, elapsed=0.0,
                       build_time=0.0, executor="", per_run_metrics=kept)


def test_paired_stats_pair_by_run_and_split_by_band():
    rng = np.random.default_rng(0)
    payload = np.linspace(0.0, 4.0, 40)
    ref = rng.uniform(0.1, 1.0, 40)            # a large spread across runs ...
    a = ref + np.where(payload < 2.0, 0.01, -0.02)   # ... and a small, paired shift
    res = _result(a, ref, payload, bands=(0.0, 2.0, 4.0))
    rows = [x for x in paired_stats(res) if x["controller"] == "a"]
    low, high = rows
    assert low["band"] == [0.0, 2.0] and low["n"] == 20 and high["n"] == 20
    assert low["median_diff"] == pytest.approx(0.01) and low["ci95"] == pytest.approx([0.01, 0.01])
    assert low["frac_below"] == 0.0 and high["frac_below"] == 1.0
    assert high["median_diff"] == pytest.approx(-0.02)
    # unpaired (the reference's runs shuffled), the same shift is lost in the spread: the pairing matters
    shuffled = _result(a, rng.permutation(ref), payload, bands=(0.0, 2.0, 4.0))
    low_s = [x for x in paired_stats(shuffled) if x["controller"] == "a"][0]
    assert low_s["ci95"][1] - low_s["ci95"][0] > 0.05
    assert paired_stats(res) == paired_stats(res)           # seeded bootstrap
    text = paired_table(res)
    assert "| 0-2 | a | 1 | 20 |" in text and "+0.01 [+0.01, +0.01]" in text and "(reference)" in text


def test_paired_stats_leave_out_pairs_where_both_diverged():
    inf = math.inf
    res = _result([0.2, inf, inf, 0.3], [0.1, inf, 0.5, 0.1], [0.5, 1.0, 1.5, 3.5], bands=(0.0, 4.0))
    row = [x for x in paired_stats(res) if x["controller"] == "a"][0]
    assert row["both_diverged"] == 1 and row["n"] == 4
    assert row["median_diff"] == pytest.approx(0.2)          # of [0.1, inf, 0.2]: one pair left out
    assert row["frac_below"] == 0.0


def test_payload_bands_default_and_random_inputs_are_named():
    assert payload_bands(SweepSpec(("fnnsmc",), runs=2, payload=(0.0, 4.0))) == ((0, 1), (1, 2), (2, 3), (3, 4))
    assert payload_bands(SweepSpec(("fnnsmc",), runs=2)) == ((-math.inf, math.inf),)
    spec = SweepSpec(("fnnsmc",), runs=2, payload=(0.0, 4.0), noise_scale=(0.5, 2.0),
                     dims=("Theta_w=10,1e4", "Kp=20:80", "model_error.seed=0,1"))
    items = {i["name"]: i for i in random_inputs(spec, True)}
    assert items["payload"]["random"] and "draw 0" in items["payload"]["generator"]
    assert not items["friction_scale"]["random"] and items["friction_scale"]["sampling"] == "fixed 1"
    assert items["measurement noise numbers"]["random"] and "(noise_seed" in items["measurement noise numbers"]["generator"]
    assert items["noise_scale"]["generator"] == "numpy.random.default_rng([seed, run, 1])"
    assert items["Kp"]["generator"] == "numpy.random.default_rng([seed, run, 2]), draw 0"
    assert "grid: 0, 1" in items["model error draws"]["generator"]
    assert items["Theta_w"]["sampling"].startswith("grid 10, 10000")


@pytest.mark.slow
def test_a_parameter_grid_runs_what_simulate_runs(tmp_path):
    """Cell P = 0 of fnnsmc equals the ablation fnnsmc_no_integral and simulate() of it; cell P = 1000 the plain
    sweep; the dimension does not undo the ablation's own setting (P stays 0 for fnnsmc_no_integral)."""
    from fnnsmc_cg.sim.simulate import simulate

    spec = SweepSpec(("fnnsmc", "fnnsmc_no_integral"), runs=2, payload=(1.0, 3.0), duration=DURATION,
                     dims=("P=0,1000",))
    res = run_sweep(spec, workers=1, out=tmp_path, plot=False)
    rows = list(csv.DictReader((tmp_path / "sweep.csv").read_text().splitlines()))
    assert [r["cell"] for r in rows[:4]] == ["0", "0", "1", "1"] and rows[0]["P"] == "0.0"
    rms = {(r["controller"], r["cell"], r["run"]): float(r["rms_error[0]"]) for r in rows}
    for run in ("0", "1"):
        assert rms[("fnnsmc", "0", run)] == rms[("fnnsmc_no_integral", "0", run)]
        assert rms[("fnnsmc_no_integral", "0", run)] == rms[("fnnsmc_no_integral", "1", run)]
        assert rms[("fnnsmc", "1", run)] != rms[("fnnsmc", "0", run)]
    plain = run_sweep(SweepSpec(("fnnsmc",), runs=2, payload=(1.0, 3.0), duration=DURATION), workers=1, plot=False)
    np.testing.assert_array_equal(plain.per_run_metrics["fnnsmc"]["rms_error[0]"],
                                  res.per_run_metrics["fnnsmc"]["rms_error[0]"][2:])
    from dataclasses import replace

    from fnnsmc_cg.scenarios import get_scenario
    payload = float(rows[0]["payload"])
    sim = simulate(presets.get_controller("fnnsmc_no_integral"), replace(get_scenario("nominal"), payload=payload),
                   duration=DURATION)
    from fnnsmc_cg.sim.metrics import compute_metrics
    assert compute_metrics(sim).rms_error[0] == pytest.approx(rms[("fnnsmc_no_integral", "0", "0")], rel=1e-9)
    doc = json.loads((tmp_path / "summary.json").read_text())
    assert doc["dimensions"][0]["applies_to"] == ["fnnsmc"]
    assert doc["cells"] == [{"P": 0.0}, {"P": 1000.0}] and doc["paired"][0]["cell"] == {"P": 0.0}


@pytest.mark.slow
def test_an_effect_grid_compiles_one_loop_per_level_and_equals_the_fixed_effect(tmp_path):
    spec = SweepSpec(("pid",), runs=2, payload=(0.0, 2.0), duration=DURATION, dims=("sensing.encoder=0,256",))
    res = run_sweep(spec, workers=1, plot=False)
    fixed = run_sweep(SweepSpec(("pid",), runs=2, payload=(0.0, 2.0), duration=DURATION,
                                effects=(("sensing", "encoder", 256.0),)), workers=1, plot=False)
    plain = run_sweep(SweepSpec(("pid",), runs=2, payload=(0.0, 2.0), duration=DURATION), workers=1, plot=False)
    got = res.per_run_metrics["pid"]["rms_error[0]"]
    np.testing.assert_array_equal(got[2:], fixed.per_run_metrics["pid"]["rms_error[0]"])
    np.testing.assert_array_equal(got[:2], plain.per_run_metrics["pid"]["rms_error[0]"])
    assert not np.array_equal(got[:2], got[2:])


def test_cli_refuses_an_unknown_parameter_in_one_line_before_any_work(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["sweep", "--controller", "fnnsmc", "--runs", "2", "--param", "Thetaw=1:2", "--out", str(out)]) == 2
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and "--param Thetaw: not a run-time parameter of fnnsmc; valid: " in err[0]
    assert "Theta_w" in err[0] and cap.out == "" and not out.exists()


@pytest.mark.slow
def test_a_dimension_can_be_limited_to_one_controller():
    spec = SweepSpec(("fnnsmc", "pid"), runs=2, dims=("Kp@fnnsmc=50,100", "Kd=100:600"))
    assert check_dimensions(spec) == {"Kp@fnnsmc": ["fnnsmc"], "Kd": ["pid"]}
    assert check_dimensions(SweepSpec(("fnnsmc", "pid"), runs=2, dims=("Kp=50,100",))) == {"Kp": ["fnnsmc", "pid"]}
    with pytest.raises(ConfigError, match="--param Kp@pid: 'pid' is not one of the sweep's controllers"):
        check_dimensions(SweepSpec(("fnnsmc",), runs=2, dims=("Kp@pid=1,2",)))
    with pytest.raises(ConfigError, match="--param Kd@fnnsmc: not a run-time parameter of fnnsmc"):
        check_dimensions(SweepSpec(("fnnsmc", "pid"), runs=2, dims=("Kd@fnnsmc=1,2",)))
    with pytest.raises(ConfigError, match="optionally @CONTROLLER"):
        parse_dimension("sensing.delay@pid=1,2")


@pytest.mark.slow
def test_a_limited_dimension_leaves_the_other_controllers_alone():
    res = run_sweep(SweepSpec(("fnnsmc", "pid"), runs=1, payload=(2.0, 2.0), duration=DURATION,
                              dims=("Kp@fnnsmc=50,100",)), workers=1, plot=False)
    f, p = (res.per_run_metrics[c]["rms_error[0]"] for c in ("fnnsmc", "pid"))
    assert f[0] != f[1] and p[0] == p[1]
