"""Scenario files that extend a named scenario (``base = "sine"``), and ``to_toml`` writing what the
loader reads (issue 22, item 9)."""
from pathlib import Path

import pytest

from symbolic.errors import ConfigError

from fnnsmc_cg.robot_formats import RobotSpec
from fnnsmc_cg.scenarios import SCENARIO_NAMES, canonical_robot, get_scenario, load_scenario, sine

DATA = Path(__file__).resolve().parent / "data"


def _write(tmp_path, text: str, name: str = "case.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _round_trip(tmp_path, sc):
    return load_scenario(_write(tmp_path, sc.to_toml(), "rt.toml"))


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_every_shipped_scenario_round_trips(tmp_path, name):
    sc = get_scenario(name)
    assert _round_trip(tmp_path, sc) == sc


@pytest.mark.slow   # builds the UR5 and Panda models (about 2 s)
@pytest.mark.parametrize("spec", ["ur5", str(DATA / "ur5.urdf"), RobotSpec(str(DATA / "panda.urdf"), tip="panda_hand"),
                                  RobotSpec(str(DATA / "ur5.urdf"), root="upper_arm_link")])
def test_robot_scenarios_round_trip(tmp_path, spec):
    pytest.importorskip("yourdfpy", reason="the URDF parser is an optional extra")
    sc = get_scenario("sine", robot=spec)
    text = sc.to_toml()
    robot_line = next(line for line in text.splitlines() if line.startswith("robot = "))
    if isinstance(spec, RobotSpec):         # the file and its chain, not the model's name
        assert robot_line.startswith('robot = {file = "') and ("tip = " in robot_line or "root = " in robot_line)
    elif spec == "ur5":
        assert robot_line == 'robot = "ur5"'
    else:
        assert robot_line == f'robot = "{spec}"'
    back = _round_trip(tmp_path, sc)
    assert back == sc and back.plant().n == sc.plant().n


def test_a_model_built_in_code_is_not_written_as_a_name():
    from symbolic.model import robot
    arm = robot.planar_arm([1.0, 1.0], [0.5, 0.5], name="mine")
    sc = sine(robot_spec=arm)
    assert sc.robot is arm
    with pytest.raises(ConfigError, match="^robot: the scenario 'sine' runs on a RobotModel built in code"):
        sc.to_toml()


def test_canonical_robot_makes_equal_scenarios_equal():
    a = get_scenario("sine", robot=str(DATA / "ur5.urdf"))
    b = get_scenario("sine", robot=RobotSpec(str(DATA / "ur5.urdf")))
    assert a == b and isinstance(a.robot, RobotSpec)
    assert canonical_robot("ur5") == "ur5" and canonical_robot(None) is None


def test_base_sine_with_a_tool_payload(tmp_path):
    f = _write(tmp_path, 'base = "sine"\nrobot = "ur5"\nduration = 2.0\n[tool_payload]\nmass = 1.5\n')
    sc, ref = load_scenario(f), get_scenario("sine", robot="ur5")
    assert sc.name == "case" and sc.tool_mass == 1.5 and sc.duration == 2.0
    assert sc.q0 == ref.q0 and sc.reference == ref.reference and sc.robot == "ur5"


def test_base_paper_scenario_overrides_and_merges(tmp_path):
    f = _write(tmp_path, 'base = "disturbance"\nname = "heavier"\npayload = 1.0\n[friction]\nviscous = [0.1, 0.2]\n')
    sc, ref = load_scenario(f), get_scenario("disturbance")
    assert sc.name == "heavier" and sc.payload == 1.0 and sc.disturbances == ref.disturbances
    assert sc.coulomb == ref.coulomb and sc.viscous == (0.1, 0.2)        # [friction] merged key by key
    f2 = _write(tmp_path, 'base = "disturbance"\n[[disturbance]]\namplitude = [1.0, 0.0]\n', "d.toml")
    assert len(load_scenario(f2).disturbances) == 1                       # arrays of tables replace


def test_base_file_chain_relative_to_each_file(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "robot.urdf").write_text((DATA / "ur5.urdf").read_text())
    _write(sub, 'base = "sine"\nrobot = "robot.urdf"\nduration = 1.0\n', "a.toml")
    f = _write(tmp_path, 'base = "sub/a.toml"\nname = "b"\n[tool_payload]\nmass = 0.5\n', "b.toml")
    sc = load_scenario(f)
    assert sc.name == "b" and sc.duration == 1.0 and sc.tool_mass == 0.5
    assert sc.robot == RobotSpec(str((sub / "robot.urdf").resolve()))
    assert _round_trip(tmp_path, sc) == sc


@pytest.mark.parametrize("text, start", [
    ('base = "nope"\n', "base: expected one of nominal"),
    ('base = 3\n', "base: expected a scenario name"),
    ('base = "case.toml"\n', "base: 'case.toml' is its own base"),
    ('base = "nominal"\nrobot = "ur5"\n', "base: scenario: 'nominal' has 2 joints, the robot 'ur5' has 6"),
    ('base = "sine"\nbogus = 1\n', "bogus: unknown key"),
    ('base = "sine"\nrobot = {file = "x.urdf", tip = 4}\n', "robot.tip: expected a non-empty string"),
    ('base = "sine"\nrobot = {path = "x.urdf"}\n', "robot.path: unknown key"),
])
def test_bad_base_names_the_key(tmp_path, text, start):
    with pytest.raises(ConfigError) as err:
        load_scenario(_write(tmp_path, text))
    assert str(err.value).startswith(start), str(err.value)


def test_base_cli(tmp_path, capsys):
    from fnnsmc_cg.cli import main
    f = _write(tmp_path, 'base = "nominal"\nduration = 0.05\n')
    assert main(["simulate", "--controller", "pid", "--scenario", str(f)]) == 0
    assert "in case on paper_arm: backend" in capsys.readouterr().out


# -- fuzz: a bad base or robot table always names its key -------------------------------------------

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

FUZZ = settings(derandomize=True, database=None, deadline=None, max_examples=40,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
JUNK = st.one_of(st.integers(-5, 5), st.floats(allow_nan=False), st.booleans(), st.lists(st.integers(0, 3), max_size=2),
                 st.text(alphabet="abc./_", max_size=6).filter(lambda t: t not in SCENARIO_NAMES),
                 st.dictionaries(st.sampled_from(["x", "file"]), st.integers(0, 3), max_size=2))


@FUZZ
@given(value=JUNK)
def test_fuzzed_base_names_base(tmp_path, value):
    from fnnsmc_cg.scenarios import scenario_from_dict
    with pytest.raises(ConfigError) as err:
        scenario_from_dict({"base": value}, base_dir=tmp_path)
    assert str(err.value).startswith("base: "), str(err.value)


@FUZZ
@given(key=st.sampled_from(["file", "root", "tip", "other"]), value=JUNK)
def test_fuzzed_robot_table_names_the_key(tmp_path, key, value):
    from fnnsmc_cg.scenarios import scenario_from_dict
    table = {"file": str(DATA / "ur5.urdf")} | {key: value}
    with pytest.raises((ConfigError, __import__("symbolic.errors", fromlist=["ModelError"]).ModelError)) as err:
        scenario_from_dict({"base": "sine", "robot": table}, base_dir=tmp_path)
    msg = str(err.value)
    assert msg.startswith((f"robot.{key}", f"base: {key}:", f"{key}:")), msg


@pytest.mark.slow   # two UR5 builds
def test_two_chains_of_one_urdf_are_different_robots(tmp_path):
    pytest.importorskip("yourdfpy", reason="the URDF parser is an optional extra")
    f = _write(tmp_path, f'base = "sine"\nrobot = "{DATA / "ur5.urdf"}"\n')
    sub = RobotSpec(str(DATA / "ur5.urdf"), root="upper_arm_link")
    from fnnsmc_cg.robot_formats import resolve_robot
    assert resolve_robot(sub).name == resolve_robot(DATA / "ur5.urdf").name      # one name, two chains
    with pytest.raises(ConfigError, match="^robot: the scenario 'case' names the robot"):
        get_scenario(f, robot=sub)
