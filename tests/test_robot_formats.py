"""Robot file formats in one registry (fnnsmc_cg.robot_formats): a format registered by this file
alone is read by ``--robot`` in every command, named in the help and in the errors."""
from __future__ import annotations

import json

import pytest

from fnnsmc_cg import robot_formats
from fnnsmc_cg.cli import main, robot_help
from fnnsmc_cg.robot_formats import register_format, resolve_robot, unregister_format
from symbolic.errors import ConfigError, ModelError
from symbolic.model.robot import DHLink, dh_arm


def _read_dh_json(path: str):
    """A test-only format: a JSON list of standard-DH rows ``{"a", "alpha", "d", "mass"}``."""
    with open(path) as fh:
        rows = json.load(fh)
    if not isinstance(rows, list) or not rows:
        raise ModelError(f"{path}: expected a non-empty JSON list of DH rows")
    links = [DHLink(a=r["a"], alpha=r["alpha"], d=r["d"], mass=r["mass"], com=(-r["a"] / 2, 0.0, 0.0))
             for r in rows]
    return dh_arm(links, gravity=(0.0, -9.81, 0.0), name="dhjson_arm")


@pytest.fixture
def dh_json(tmp_path):
    """Register ``.dhjson`` for one test; write a 2-link planar arm in it."""
    register_format(".dhjson", "a DH table in JSON", _read_dh_json)
    path = tmp_path / "arm.dhjson"
    path.write_text(json.dumps([{"a": 0.5, "alpha": 0.0, "d": 0.0, "mass": 2.0},
                                {"a": 0.4, "alpha": 0.0, "d": 0.0, "mass": 1.0}]))
    yield path
    unregister_format(".dhjson")


def test_registered_format_resolves(dh_json):
    model = resolve_robot(str(dh_json))
    assert (model.name, model.n) == ("dhjson_arm", 2)
    assert resolve_robot(dh_json.name, base_dir=dh_json.parent) is model  # read once per content version
    assert "a DH table in JSON (.dhjson)" in robot_help()
    with pytest.raises(ModelError, match=r"a path to a \.toml or \.urdf or \.dhjson file, got 'arm\.sdf'"):
        resolve_robot("arm.sdf")


def test_unregistered_format_is_refused(dh_json, tmp_path):
    unregister_format(".dhjson")
    try:
        with pytest.raises(ModelError, match=r"a path to a \.toml or \.urdf file, got"):
            resolve_robot(str(dh_json))
        assert ".dhjson" not in robot_help()
    finally:
        register_format(".dhjson", "a DH table in JSON", _read_dh_json)


@pytest.mark.slow
def test_registered_format_through_the_cli(dh_json, tmp_path, capsys):
    assert main(["check", "--robot", str(dh_json)]) == 0
    assert "3 of 3 checks hold" in capsys.readouterr().out
    out = tmp_path / "run.json"
    assert main(["simulate", "--robot", str(dh_json), "--controller", "pid", "--duration", "0.05",
                 "--json", str(out)]) == 0
    assert json.loads(out.read_text())["robot"] == "dhjson_arm"


def test_file_content_errors_come_from_the_loader(dh_json):
    dh_json.write_text("{}")
    with pytest.raises(ModelError, match="expected a non-empty JSON list of DH rows"):
        resolve_robot(str(dh_json))
    assert main(["check", "--robot", str(dh_json)]) == 2


@pytest.mark.parametrize("suffix, match", [
    ("urdf", "suffix: expected a file suffix such as '.urdf', got 'urdf'"),
    (".", "suffix: expected a file suffix"),
    ("./x", "suffix: expected a file suffix"),
    (".URDF", "suffix: the robot file format '.urdf' is already registered"),
])
def test_register_format_bad_input(suffix, match):
    with pytest.raises(ConfigError, match=match):
        register_format(suffix, "x", _read_dh_json)


def test_register_format_needs_a_callable():
    with pytest.raises(ConfigError, match="loader: expected a callable"):
        register_format(".x1", "x", "not callable")
    assert ".x1" not in robot_formats.ROBOT_FORMATS


def test_unregister_unknown():
    with pytest.raises(ConfigError, match=r"no robot file format '\.nope' is registered \(registered: \.toml, \.urdf"):
        unregister_format(".nope")
