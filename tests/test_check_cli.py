"""``fnnsmc-cg check``: table, JSON, model listing and bad input (fnnsmc_cg.checks via fnnsmc_cg.cli)."""
import json
import math

import numpy as np
import pytest

from fnnsmc_cg import checks
from fnnsmc_cg.cli import main
from fnnsmc_cg.presets import MODEL_NAMES
from symbolic.verify.checkresult import CheckResult

KEYS = {"name", "holds", "method", "samples", "figures", "counterexample", "detail"}
PAPER_NAMES = (["P1_inertia", "P2_skew_symmetry", "P3_bounds"]
               + [f"printed_vs_derived:{m}[{i},{j}]" for m in "MC" for i in range(2) for j in range(2)]
               + ["printed_vs_derived:G[0]", "printed_vs_derived:G[1]",
                  "P4_disturbance_bound", "P4_disturbance_bound:experiment2"])


@pytest.mark.slow
def test_paper_table_and_json(capsys, tmp_path):
    paper_json = tmp_path / "paper.json"
    rc = main(["check", "--json", str(paper_json)])
    out, err = capsys.readouterr()
    assert rc == 0 and err == ""      # a failing printed entry is a finding, not an error
    lines = out.splitlines()
    assert lines[0] == "paper_arm: 2 controlled joints: 1 (joint1), 2 (joint2)"   # the joints line, once
    assert lines[1].split()[:5] == ["check", "holds", "method", "samples", "figures"]
    for name in PAPER_NAMES:
        assert any(line.startswith(name + " ") for line in lines), name
    g_row = next(line for line in lines if line.startswith("printed_vs_derived:G[0] "))
    assert g_row.split()[1] == "NO"
    assert "counterexample:" in out
    data = json.loads(paper_json.read_text())
    assert list(data) == ["results"]
    assert all(set(r) == KEYS for r in data["results"])
    names = [r["name"] for r in data["results"]]
    assert names[:len(PAPER_NAMES)] == PAPER_NAMES   # the Lyapunov results may follow
    by = {r["name"]: r for r in data["results"]}
    assert [n for n in PAPER_NAMES if not by[n]["holds"]] == ["printed_vs_derived:G[0]"]
    # hand value of eq. (5) for eq. (29): ||0.5 sin(t) [1, 1]|| <= 0.5 sqrt(2)
    np.testing.assert_allclose(by["P4_disturbance_bound"]["figures"]["d_e"], 0.5 * math.sqrt(2), rtol=1e-12)
    # the experiment's bound: at least the 25/50 amplitudes' norm minus the nominal part
    assert by["P4_disturbance_bound:experiment2"]["figures"]["d_e"] >= math.hypot(25, 50) - 0.5 * math.sqrt(2)
    # the table's lines are bounded; the JSON keeps the whole figures
    table = out.split("\n\n")[0].splitlines()
    name_w = max(len(line.split()[0]) for line in table[2:])
    assert max(len(line) for line in table) <= name_w + 40 + checks.FIGURES_WIDTH
    assert max(len(json.dumps(r["figures"])) for r in data["results"]) > checks.FIGURES_WIDTH
    assert by["P2_skew_symmetry"]["method"] == "exact" and by["P2_skew_symmetry"]["samples"] is None


def test_json_is_plain_for_numpy_values(tmp_path):
    r = CheckResult("x", True, "sampled", 3, {"a": np.float64(1.5), "b": np.arange(2), "c": np.bool_(True)},
                    {"q": np.array([0.1, 0.2])}, "d")
    path = checks.write_json([r], tmp_path / "x.json")
    data = json.loads(path.read_text())
    assert data == {"results": [{"name": "x", "holds": True, "method": "sampled", "samples": 3,
                                 "figures": {"a": 1.5, "b": [0, 1], "c": True}, "counterexample": {"q": [0.1, 0.2]},
                                 "detail": "d"}]}


@pytest.mark.parametrize("model", ["paper_printed", "planar3_rod"])
@pytest.mark.slow
def test_other_models(capsys, model):
    rc = main(["check", "--model", model, "--samples", "200"])
    out, _ = capsys.readouterr()
    assert rc == 0 and "P2_skew_symmetry" in out
    assert ("printed_vs_derived:G[0]" in out) == (model == "paper_printed")
    assert "P4_disturbance_bound" not in out


def test_list_models(capsys):
    assert main(["check", "--list-models"]) == 0
    assert capsys.readouterr().out.splitlines() == list(MODEL_NAMES)


@pytest.mark.parametrize("argv, word", [
    (["check", "--model", "nope"], "robot"),
    (["check", "--robot", "nope.urdf"], "does not exist"),
    (["check", "--samples", "0"], "samples"),
    # --controller: checked before any work (issue 21)
    (["check", "--robot", "planar3", "--controller", "nope"], "controller"),
    (["check", "--robot", "planar3", "--controller", "fnnsmc", "--compensation", "half"], "--compensation"),
    (["check", "--robot", "planar3", "--controller", "pid", "--compensation", "full"], "no model compensation"),
    (["check", "--robot", "planar3", "--controller", "fnnsmc", "--gain", "Foo=1"], "--gain"),
    (["check", "--robot", "planar3", "--controller", "fnnsmc", "--gain", "Kp=1,2"], "3 values"),
    (["check", "--robot", "planar3", "--controller", "fnnsmc", "--gain", "Kp"], "NAME=VALUE"),
    (["check", "--robot", "planar3", "--controller", "fnnsmc", "--xi0", "-1"], "xi_0"),
    (["check", "--robot", "planar3", "--controller", "fnnsmc", "--samples", "0"], "samples"),
    (["check", "--robot", "planar3", "--gain", "Kp=1"], "needs --controller"),
    (["check", "--robot", "planar3", "--compensation", "full"], "needs --controller"),
    (["check", "--list-models", "--controller", "fnnsmc"], "--list-models"),
])
def test_bad_input_exit_2(capsys, argv, word):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and word in err and "error" in err


@pytest.mark.slow
def test_extra_checks_are_one_line_to_add(monkeypatch):
    extra = CheckResult("lyapunov_step:demo", True, "exact")
    monkeypatch.setitem(checks.EXTRA_CHECKS, "paper_printed", [lambda samples: [extra]])
    names = [r.name for r in checks.run_checks("paper_printed", samples=64)]
    assert names[-1] == "lyapunov_step:demo"


def test_figures_cell_is_capped():
    long = CheckResult("lyapunov_step:long", True, "exact", None, {"terms": list(range(400))}, None, "d")
    short = CheckResult("P3_bounds", True, "sampled", 10, {"C_k": 1.5, "G_k": 2.0}, None, "d")
    lines = checks.format_table([long, short]).splitlines()
    row = next(line for line in lines if line.startswith("lyapunov_step:long "))
    cell = row[lines[0].index("figures"):]
    assert len(cell) == checks.FIGURES_WIDTH and cell.endswith("...") and cell.startswith("terms = [0, 1, 2")
    assert next(line for line in lines if line.startswith("P3_bounds ")).endswith("C_k = 1.5, G_k = 2")  # short: whole


def test_table_caps_long_counterexamples():
    from fnnsmc_cg.checks import COUNTEREXAMPLE_WIDTH, format_table
    from symbolic.verify.checkresult import CheckResult
    r = CheckResult("x", False, "sampled", 1, counterexample={"point": list(range(500))}, detail="d")
    line = [ln for ln in format_table([r]).splitlines() if ln.startswith("  counterexample:")][0]
    assert line.endswith("(the whole point is in --json)")
    assert len(line) < COUNTEREXAMPLE_WIDTH + 60


@pytest.mark.slow
def test_controller_chain_table_and_json(capsys, tmp_path):
    path = tmp_path / "c.json"
    rc = main(["check", "--robot", "planar3", "--controller", "fnnsmc", "--gain", "Ks=0.5", "--xi0", "0",
               "--samples", "200", "--json", str(path)])
    out, err = capsys.readouterr()
    assert rc == 0 and err == ""
    data = json.loads(path.read_text())
    assert list(data) == ["results", "controller"]
    c = data["controller"]
    assert c["kind"] == "fnnsmc" and c["chain"] and c["note"] is None and c["compensation"] == "paper"
    assert c["gains"]["Ks"] == [0.5, 0.5, 0.5] and c["xi_0"] == 0.0 and c["d_e"] == 0.0
    names = [r["name"] for r in data["results"]]
    assert names[:3] == ["P1_inertia", "P2_skew_symmetry", "P3_bounds"]
    chain = [n for n in names if n.startswith("lyapunov_")]
    assert chain[-3:] == ["lyapunov_paper:gain_condition", "lyapunov_paper:final_claim",
                          "lyapunov_paper:final_claim_eps"]
    assert names[names.index(chain[-1]) + 1:] == [n for n in names if n.startswith("loop:")]  # then the closed loop
    assert all(r["holds"] for r in data["results"] if r["name"].startswith("lyapunov_")), \
        [r["name"] for r in data["results"] if not r["holds"]]
    assert "lyapunov_paper:step_controller_matches_chain" in out


@pytest.mark.slow
def test_controller_without_a_chain_says_so(capsys, tmp_path):
    path = tmp_path / "p.json"
    rc = main(["check", "--robot", "planar3", "--controller", "pid", "--samples", "64", "--json", str(path)])
    out, err = capsys.readouterr()
    assert rc == 0 and err == ""
    last = out.rstrip().splitlines()[-1]
    assert last == "pid: no Lyapunov chain (the paper's proof is for the FNN-SMC); model and closed-loop checks only"
    data = json.loads(path.read_text())
    names = [r["name"] for r in data["results"]]
    assert names[:3] == ["P1_inertia", "P2_skew_symmetry", "P3_bounds"]
    assert names[3:] and all(n.startswith("loop:") for n in names[3:])   # the closed-loop checks, no chain
    assert data["controller"]["chain"] is False
