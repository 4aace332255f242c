"""fnnsmc-cg sweep: ranges, reproducibility, streaming output, the CLI's errors."""
import csv
import json

import numpy as np
import pytest

from fnnsmc_cg import cli
from fnnsmc_cg.sim.sweep import BLOCK, SweepSpec, draw_run, parse_range, quantile_table, run_sweep
from symbolic.errors import ConfigError

#: Short runs: the compiled loop is the one of a 10 s sweep (the chunk does not depend on the length).
DURATION = 0.5


@pytest.mark.parametrize("text, minimum, match", [
    ("5:1", None, r"--payload: expected LO <= HI, got LO = 5 > HI = 1"),
    ("a:b", None, "--payload: expected LO:HI or a single number"),
    ("1:2:3", None, "--payload: expected LO:HI"),
    ("-1:2", 0.0, "--payload: expected values >= 0"),
    ("nan:1", None, "--payload: expected finite numbers"),
])
def test_parse_range_rejects(text, minimum, match):
    with pytest.raises(ConfigError, match=match):
        parse_range("--payload", text, minimum)


def test_parse_range_accepts_a_range_and_a_single_value():
    assert parse_range("--payload", "0:5", 0.0) == (0.0, 5.0)
    assert parse_range("--payload", "2.5") == (2.5, 2.5)


def test_draws_depend_on_seed_and_run_only_and_stay_in_range():
    spec = SweepSpec(("fnnsmc",), runs=50, payload=(1.0, 4.0), friction_scale=(0.5, 1.5), q0_spread=0.05, seed=7)
    draws = [draw_run(spec, r, (0.0, 1.0, 1.0), (0.1, -0.1)) for r in range(50)]
    theta = np.array([d[0] for d in draws])
    q0 = np.array([d[1] for d in draws])
    assert np.all((theta[:, 0] >= 1.0) & (theta[:, 0] <= 4.0)) and np.ptp(theta[:, 0]) > 2.0
    assert np.all((theta[:, 1] >= 0.5) & (theta[:, 1] <= 1.5))
    np.testing.assert_array_equal(theta[:, 2], 1.0)            # a fixed range is fixed
    assert np.all(np.abs(q0 - [0.1, -0.1]) <= 0.05)
    again = draw_run(spec, 17, (0.0, 1.0, 1.0), (0.1, -0.1))
    np.testing.assert_array_equal(again[0], theta[17])
    other = draw_run(SweepSpec(("fnnsmc",), runs=50, payload=(1.0, 4.0), seed=8), 17, (0, 1, 1), (0.1, -0.1))
    assert other[0][0] != theta[17, 0]


@pytest.mark.slow
def test_sweep_is_bit_reproducible_across_worker_counts(tmp_path):
    runs = BLOCK + 2           # two blocks, the second one short
    spec = SweepSpec(("fnnsmc",), runs=runs, payload=(0.0, 5.0), disturbance_scale=(0.0, 2.0), q0_spread=0.05,
                     seed=3, duration=DURATION)
    one = run_sweep(spec, workers=1, out=tmp_path / "w1", plot=False)
    two = run_sweep(spec, workers=2, out=tmp_path / "w2", plot=False)
    text = (tmp_path / "w1" / "sweep.csv").read_text()
    assert text == (tmp_path / "w2" / "sweep.csv").read_text()
    rows = list(csv.DictReader(text.splitlines()))
    assert [int(r["run"]) for r in rows] == list(range(runs)) and {r["seed"] for r in rows} == {"3"}
    payloads = np.array([float(r["payload"]) for r in rows])
    assert payloads.min() >= 0.0 and payloads.max() <= 5.0 and np.ptp(payloads) > 1.0
    rms = np.array([float(r["rms_error[0]"]) for r in rows])
    assert np.all(np.isfinite(rms)) and np.ptp(rms) > 0           # different plants, different runs
    q = one.table["fnnsmc"]["rms_error[0]"]
    assert q["q05"] <= q["q50"] <= q["q95"] <= q["max"] == pytest.approx(rms.max(), rel=1e-15)
    assert two.table == one.table
    summary = json.loads((tmp_path / "w1" / "summary.json").read_text())
    assert summary["settings"]["seed"] == 3 and summary["settings"]["payload"] == [0.0, 5.0]
    assert summary["settings"]["workers"] == 1 and summary["samples_per_run"] == int(DURATION / 1e-3)


@pytest.mark.slow
def test_cli_sweep_two_controllers_writes_table_csv_plot(tmp_path, capsys):
    out = tmp_path / "s"
    code = cli.main(["sweep", "--controller", "fnnsmc", "--controller", "pid", "--runs", "2", "--payload", "0:5",
                     "--duration", str(DURATION), "--workers", "1", "--seed", "1", "--out", str(out), "--no-plot"])
    assert code == 0
    text = capsys.readouterr().out
    assert "| fnnsmc | rms_error[0] |" in text and "| pid | rms_error[1] |" in text
    rows = list(csv.DictReader((out / "sweep.csv").read_text().splitlines()))
    assert [r["controller"] for r in rows] == ["fnnsmc", "fnnsmc", "pid", "pid"]
    assert [r["payload"] for r in rows[:2]] == [r["payload"] for r in rows[2:]]   # the same draws
    assert not (out / "sweep.png").exists()


@pytest.mark.slow
def test_plot_sweep_one_series_per_controller_against_payload():
    from fnnsmc_cg.sim.sweep import SweepResult, plot_sweep
    rng = np.random.default_rng(0)
    kept = {c: {"payload": rng.uniform(0, 5, 6), "rms_error[0]": rng.uniform(0.01, 0.1, 6),
                "rms_error[1]": np.r_[np.nan, rng.uniform(0.01, 0.1, 5)]} for c in ("fnnsmc", "pid")}
    res = SweepResult(spec=SweepSpec(("fnnsmc", "pid"), runs=6, payload=(0.0, 5.0)), table={}, csv_path=None,
                      json_path=None, plot_path=None, elapsed=0.0, build_time=0.0, executor="x", per_run_metrics=kept)
    fig = plot_sweep(res)
    axes = fig.get_axes()
    assert len(axes) == 2 and [len(ax.get_lines()) for ax in axes] == [2, 2]
    assert len(axes[1].get_lines()[0].get_xdata()) == 5        # the non-finite run is left out


@pytest.mark.parametrize("argv, match", [
    (["--runs", "-3"], "--runs: expected an integer >= 1, got -3"),
    (["--runs", "2", "--payload", "5:1"], "--payload: expected LO <= HI"),
    (["--runs", "2", "--friction-scale=-1:1"], "--friction-scale: expected values >= 0"),
    (["--runs", "2", "--scheduler", "tcp://127.0.0.1:1"], "scheduler: only with --executor dask"),
    (["--runs", "2", "--workers", "0"], "workers: expected an integer >= 1"),
    (["--runs", "2", "--executor", "spark"], "invalid choice: 'spark'"),
])
def test_cli_sweep_bad_input_is_one_line_exit_2(argv, match, capsys, tmp_path):
    code = None
    try:
        code = cli.main(["sweep", "--controller", "fnnsmc", "--out", str(tmp_path / "o"), *argv])
    except SystemExit as exc:      # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and match in err


def test_quantile_table_lists_every_controller_and_metric():
    from fnnsmc_cg.sim.sweep import SweepResult
    q = {"q05": 1.0, "q50": 2.0, "q95": 3.0, "max": 4.0}
    res = SweepResult(spec=SweepSpec(("a", "b"), runs=5), table={"a": {"diverged": 1, "rms_error[0]": q},
                                                                 "b": {"diverged": 0, "rms_error[0]": q}},
                      csv_path=None, json_path=None, plot_path=None, elapsed=0.0, build_time=0.0, executor="x")
    lines = quantile_table(res).splitlines()
    assert lines[0].endswith("diverged / 5 |") and lines[2] == "| a | rms_error[0] | 1 | 2 | 3 | 4 | 1 |"
    assert len(lines) == 4


@pytest.mark.slow
def test_a_diverged_run_is_counted_and_unbounded(tmp_path):
    spec = SweepSpec(("fnnsmc",), runs=1, disturbance_scale=(1e6, 1e6), duration=DURATION)  # the bound (MAX_ABS)
    res = run_sweep(spec, workers=1, out=tmp_path, plot=False)
    assert res.table["fnnsmc"]["diverged"] == 1
    assert res.table["fnnsmc"]["rms_error[0]"]["q50"] == np.inf
    row = next(csv.DictReader((tmp_path / "sweep.csv").read_text().splitlines()))
    assert row["diverged"] == "1.0" and float(row["max_abs_error"]) > 10.0 and row["rms_torque[1]"] == "inf"
