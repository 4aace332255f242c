"""fnnsmc-cg bench: the statistics, the C harness, the tables and the CLI's errors."""
import json

import numpy as np
import pytest

from fnnsmc_cg import timing as benchmark, cli, presets
from fnnsmc_cg.scenarios import get_scenario
from symbolic.errors import ConfigError


def test_stat_median_and_spread():
    s = benchmark.stat([5.0, 1.0, 3.0, 2.0, 4.0])
    assert (s["median"], s["min"], s["max"], s["q25"], s["q75"], s["n"]) == (3.0, 1.0, 5.0, 2.0, 4.0, 5)
    with pytest.raises(ConfigError, match="samples: expected at least one measurement"):
        benchmark.stat([])


@pytest.mark.slow
def test_machine_names_cpu_cores_and_compilers():
    m = benchmark.machine()
    assert m["cores"] >= 1 and m["cpu"] and "casadi" in m
    assert set(m["compilers"]) == set(benchmark.compilers())


@pytest.mark.slow
def test_c_harness_times_the_api_step_and_the_kernel_without_errors():
    ctrl = presets.get_controller("pid")
    cc = sorted(benchmark.compilers())[:1]
    res = benchmark.c_step_ns(ctrl, get_scenario("nominal", duration=0.1), rounds=1, reps=2, calls=200, samples=50,
                              compiler_names=cc)
    assert list(res) == cc
    for v in res.values():
        assert v["errors"] == 0 and v["api"]["n"] == 2 and v["kernel"]["n"] == 2
        assert 0 < v["api"]["min"] <= v["api"]["median"] < 1e6    # ns per step: far below a millisecond


def _fake_doc():
    s = lambda x: benchmark.stat([x, 1.1 * x])  # noqa: E731
    return {"machine": benchmark.machine(),
            "step": {"c": {"gcc": {"api": s(300.0), "kernel": s(200.0), "errors": 0}},
                     "python": {"compiled": s(50.0), "vm": s(60.0), "numpy": s(60.0)}},
            "rollout": {"samples": 10000, **{k: s(v) for k, v in (
                ("c_loop", 4.0), ("batch_per_run", 4.0), ("c_call", 10.0), ("c_call_cpu", 10.0), ("vm_loop", 40.0),
                ("vm_call", 50.0), ("vm_call_cpu", 50.0), ("numpy_loop", 1200.0), ("numpy_call_cpu", 1200.0),
                ("c_loop_cpu", 4.0), ("numpy_loop_cpu", 1200.0))}},
            "build": {"c_lines": 100, **{k: s(1.0) for k in ("build_s", "codegen_s", "compile_cold_s",
                                                             "compile_warm_s")}}}


def test_bench_table_ratios_of_medians():
    text = benchmark.bench_table(_fake_doc())
    assert "| C API step (checks), gcc -O2 [ns] | 315 [300, 330] | 200x |" in text
    assert "| NumPy loop | 1.26e+03 [1.2e+03, 1.32e+03] | 300.0x |" in text
    assert "| NumPy loop, CPU time | 1.26e+03 [1.2e+03, 1.32e+03] | 300.0x |" in text


@pytest.mark.parametrize("argv, match", [
    (["--rule", "26"], "rules: expected square numbers"),
    (["--robot", "nosuch"], "robots: expected names of"),
])
def test_cli_bench_bad_input_is_one_line_exit_2(argv, match, capsys):
    code = cli.main(["bench", *argv])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and match in err


def test_cli_bench_writes_json(monkeypatch, tmp_path, capsys):
    """The command's plumbing with the measurement replaced (the real one takes a minute)."""
    seen = {}

    def fake(**kw):
        seen.update(kw)
        return {**_fake_doc(), "step_ns_c": 315.0}
    monkeypatch.setattr(benchmark, "run_bench", fake)
    out = tmp_path / "b.json"
    assert cli.main(["bench", "--quick", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["step_ns_c"] == 315.0 and seen["quick"] is True and doc["elapsed_s"] >= 0
    assert "| compiled loop | 4.2 [4, 4.4] | 1.0x |" in capsys.readouterr().out


def test_gcc_drops_the_slp_vectorizer_only_on_large_steps(monkeypatch):
    ctrl = presets.get_controller("fnnsmc")          # 1,366 instructions: the plain -O2
    assert benchmark.c_flags(ctrl, "gcc") == benchmark.C_FLAGS == benchmark.c_flags(ctrl, "clang")
    monkeypatch.setattr(benchmark, "GCC_LARGE_STEP", ctrl.step.n_instructions() - 1)
    assert benchmark.c_flags(ctrl, "gcc") == benchmark.C_FLAGS + ("-fno-tree-slp-vectorize",)
    assert benchmark.c_flags(ctrl, "clang") == benchmark.C_FLAGS   # a gcc flag: clang keeps its own
