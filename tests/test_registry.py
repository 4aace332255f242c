"""The registries: names, labels and help come from one entry; adding a controller is one entry."""
from __future__ import annotations

import json

import pytest

from fnnsmc_cg import presets
from fnnsmc_cg.cli import build_parser, main
from fnnsmc_cg.registry import ControllerEntry, Registry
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


def test_adding_a_controller_is_one_registry_entry(tmp_path, capsys):
    with presets.CONTROLLERS.registered("pd", "PD", _pd, "PID without the integral", kind="pid"):
        assert "pd (PID without the integral)" in presets.CONTROLLERS.help()
        assert presets.get_controller("pd").name == "paper_pd"
        out = tmp_path / "pd.json"
        assert main(["simulate", "--controller", "pd", "--duration", "0.5", "--json", str(out)]) == 0
        doc = json.loads(out.read_text())
        assert doc["controller"] == "pd" and doc["controller_name"] == "paper_pd"
        capsys.readouterr()
        assert main(["simulate", "--controller", "pdx", "--duration", "0.5"]) == 2
        assert ("controller: expected one of pid, af, fnnsmc, smc, ct, fnnsmc_printed, fnnsmc_no_robust, "
                "fnnsmc_no_integral, fnnsmc_no_switching, pd") in capsys.readouterr().err
    assert "pd" not in presets.CONTROLLERS and "pd" not in presets.CONTROLLER_NAMES


def test_names_is_a_live_tuple():
    r = Registry("gadget", entry_type=ControllerEntry)
    public, kinds = r.view(), r.view(lambda e: e.linearize, attr="kind", public_only=False)
    assert public == () and len(public) == 0 and list(public) == []
    r.register("a", "A", lambda: 1, "first", linearize=True)
    r.register("b", "B", lambda: 2, "second", public=False, kind="a", linearize=True)
    r.register("c", "C", lambda: 3, "third", kind="c")
    assert public == ("a", "c") and public == ["a", "c"] and public[1] == "c" and "b" not in public
    assert kinds == ("a",)                                  # each kind once, non-public entries included
    assert public + ("x",) == ("a", "c", "x") and ("x",) + public == ("x", "a", "c")
    assert r.select(lambda e: e.kind == "a", public_only=False) == ("a", "b")
    assert r.find(lambda e: e.kind == "a").name == "a" and r.find(lambda e: e.kind == "z") is None
    assert "a" in repr(public)
    with pytest.raises(TypeError):
        hash(public)
    r.unregister("a")
    assert public == ("c",) and kinds == ("a",)


def test_registry_rejects_bad_entries():
    with pytest.raises(ConfigError, match="entry_type: expected Entry or a subclass"):
        Registry("gadget", entry_type=dict)
    r = Registry("gadget")
    with pytest.raises(ConfigError, match="gadget: unknown field role for 'a'; expected none"):
        r.register("a", "A", lambda: 1, "first", role="baseline")
    with pytest.raises(ConfigError, match="name: expected a non-empty str for the gadget, got ''"):
        r.register("", "A", lambda: 1, "first")
    c = Registry("controller", entry_type=ControllerEntry)
    with pytest.raises(ConfigError, match="linearize: expected True or False, got 1"):
        c.register("a", "A", lambda: 1, "first", linearize=1)
    with pytest.raises(ConfigError, match="numpy: expected a callable"):
        c.register("a", "A", lambda: 1, "first", numpy="yes")
    with pytest.raises(ConfigError, match="kind: expected the Controller.kind"):
        c.register("a", "A", lambda: 1, "first", kind="")
    assert len(c) == 0


@pytest.mark.parametrize("entry", list(presets.CONTROLLERS), ids=lambda e: e.name)
def test_each_entry_states_the_facts_of_the_controller_it_builds(entry):
    """The kind a registry entry names is the kind its builder returns, every parameter has its meaning,
    and the lists derived from the facts are the ones the toolkit had as constants."""
    c = presets.get_controller(entry.name)
    assert c.kind == entry.kind
    assert c.missing_meanings() == ()
    assert ("F_R" in c.feedforward) == (entry.kind in ("fnnsmc", "smc", "ct"))


def test_the_lists_derived_from_the_facts():
    from fnnsmc_cg.report import claims
    from fnnsmc_cg.sim import numpy_ref
    assert presets.CONTROLLER_NAMES == ("pid", "af", "fnnsmc", "smc", "ct")
    assert presets.VARIANT_NAMES == ("fnnsmc_printed",)
    assert presets.LINEARIZED == ("pid", "af", "fnnsmc", "smc", "ct")
    assert presets.NUMPY_KINDS == presets.numpy_kinds() == ("pid", "fnnsmc")
    assert presets.FOR_ANY_ROBOT == ("pid", "fnnsmc", "smc", "ct")
    assert claims.CONTROLLERS == ("pid", "af", "fnnsmc", "smc")
    assert claims.COMPARED == ("pid", "af", "fnnsmc") and claims.BASELINES == ("pid", "af")
