"""The registries: names, labels and help come from one entry; adding a controller is one entry."""
from __future__ import annotations

import json

import pytest

from fnnsmc_cg import presets
from fnnsmc_cg.cli import build_parser, main
from fnnsmc_cg.registry import Entry, Registry
from fnnsmc_cg.scenarios import SCENARIOS
from symbolic.control.controller import PIDGains, pid_controller
from symbolic.errors import ConfigError, ModelError


def test_registry_basics():
    r = Registry("gadget")
    r.register("a", "A", lambda: 1, "first")
    r.register("b", "B", lambda: 2, "second", public=False)
    assert r.names() == ("a",) and r.names(public_only=False) == ("a", "b")
    assert r.build("b") == 2 and r.label("a") == "A" and r.labels() == {"a": "A", "b": "B"}
    assert r.help() == "a (first)" and "b" in r and len(r) == 2
    with pytest.raises(ConfigError, match="gadget: the name 'a' is already registered"):
        r.register("a", "A", lambda: 1, "again")
    with pytest.raises(ConfigError, match="gadget: expected one of a, b, got 'c'"):
        r.get("c")


def test_each_registry_raises_its_own_error():
    with pytest.raises(ModelError, match="model: expected one of"):
        presets.ROBOTS.get("nope")
    with pytest.raises(ConfigError, match="controller: expected one of"):
        presets.CONTROLLERS.get("nope")
    with pytest.raises(ConfigError, match="scenario: expected one of"):
        SCENARIOS.get("nope")


def test_cli_help_is_generated_from_the_registries():
    text = build_parser()._subparsers._group_actions[0].choices["simulate"].format_help()
    for e in presets.CONTROLLERS:
        assert (e.name in text) == e.public
    for e in SCENARIOS:
        assert e.name in text


def _pd(Ts: float = presets.TS, name: str = "paper_pd"):
    """A PD controller: the PID builder of symbolic/control/controller.py with Ki = 0."""
    return pid_controller(PIDGains(Kp=presets.PID_GAINS["Kp"], Ki=(0.0, 0.0), Kd=presets.PID_GAINS["Kd"], Ts=Ts),
                          name=name)


def test_adding_a_controller_is_one_registry_entry(monkeypatch, tmp_path, capsys):
    entry = Entry("pd", "PD", _pd, "PID without the integral")
    monkeypatch.setitem(presets.CONTROLLERS._entries, "pd", entry)
    assert "pd (PID without the integral)" in presets.CONTROLLERS.help()
    assert presets.get_controller("pd").name == "paper_pd"
    out = tmp_path / "pd.json"
    assert main(["simulate", "--controller", "pd", "--duration", "0.5", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["controller"] == "pd" and doc["controller_name"] == "paper_pd"
    capsys.readouterr()
    assert main(["simulate", "--controller", "pdx", "--duration", "0.5"]) == 2
    assert "controller: expected one of pid, af, fnnsmc, smc, ct, fnnsmc_printed, pd" in capsys.readouterr().err
