"""Property tests of the public robot builders (hypothesis, derandomised; issue 13, item 5).

* Random valid arms (planar, DH, general serial chains with revolute and prismatic joints) give an
  inertia matrix that is symmetric and positive definite at random configurations (Property 1).
* A builder call with one invalid value (not a number, not finite, beyond MODEL_BOUND = 1e6, of
  the wrong sign or type) always raises ModelError whose message starts with that argument's
  name, never another exception; the same for one invalid key of a robot file.
"""
import math
import random

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from symbolic.model import robot
from symbolic.model.chain import MODEL_BOUND, Body, Joint, SerialChain, transform
from symbolic.errors import ModelError
from symbolic.model.toml_file import read_robot_file

#: Derandomised (the same examples every run), no example database, no deadline (the machine is shared).
BUILDS = settings(derandomize=True, database=None, deadline=None, max_examples=4,
                  suppress_health_check=[HealthCheck.too_slow])
CHECKS = settings(derandomize=True, database=None, deadline=None, max_examples=40,
                  suppress_health_check=[HealthCheck.too_slow])

# slow: each test runs 4 model builds or 25 rejected calls (0.2-0.8 s)
pytestmark = pytest.mark.slow

#: Configurations per model at which M is checked.
N_Q = 20


def _box_inertia(rng, m):
    """Inertia of a solid box of mass m and random sides about its centre: a physical tensor
    (principal moments satisfy the triangle inequality), rotated by a random rotation."""
    x, y, z = (rng.uniform(0.02, 0.5) for _ in range(3))
    R = transform((0, 0, 0), [rng.uniform(-math.pi, math.pi) for _ in range(3)])[:3, :3]
    return R @ np.diag([m * (y * y + z * z), m * (x * x + z * z), m * (x * x + y * y)]) / 12.0 @ R.T


def _assert_spd_at_random_q(model, rng):
    for _ in range(N_Q):
        q = [rng.uniform(-math.pi, math.pi) for _ in range(model.n)]
        M = model.eval_M(q)
        assert np.all(np.isfinite(M))
        # M = 0.5 (A + A^T) by construction: symmetric to the last bit
        np.testing.assert_array_equal(M, M.T)
        eig = np.linalg.eigvalsh(M)
        # positive definite with margin: 1e-9 relative (the arms here have condition numbers < 1e7)
        assert eig.min() > 1e-9 * eig.max(), (q, eig)
        np.linalg.cholesky(M)


# ---------------------------------------------------------------------------------------------
# valid arms: M symmetric positive definite

@BUILDS
@given(n=st.integers(1, 4), link=st.sampled_from(["point", "rod"]), seed=st.integers(0, 2 ** 32 - 1))
def test_random_planar_arms_have_spd_M(n, link, seed):
    rng = random.Random(seed)
    masses = [rng.uniform(0.01, 100.0) for _ in range(n)]
    lengths = [rng.uniform(0.05, 5.0) for _ in range(n)]
    arm = robot.planar_arm(masses, lengths, gravity=(rng.uniform(-20, 20), rng.uniform(-20, 20)), link=link)
    _assert_spd_at_random_q(arm, rng)


@BUILDS
@given(n=st.integers(1, 3), convention=st.sampled_from(robot.DH_CONVENTIONS), seed=st.integers(0, 2 ** 32 - 1))
def test_random_dh_arms_have_spd_M(n, convention, seed):
    rng = random.Random(seed)
    links = []
    for _ in range(n):
        joint = rng.choice(["revolute", "revolute", "prismatic"])
        m = rng.uniform(0.1, 20.0)
        links.append(robot.DHLink(
            d=rng.uniform(-0.5, 0.5) if joint == "revolute" else 0.0, a=rng.uniform(-0.5, 0.5),
            alpha=rng.choice([0.0, math.pi / 2, -math.pi / 2, rng.uniform(-math.pi, math.pi)]), mass=m,
            com=[rng.uniform(-0.2, 0.2) for _ in range(3)], inertia=_box_inertia(rng, m).tolist(),
            offset=rng.uniform(-1, 1), joint=joint, motor_inertia=rng.choice([0.0, rng.uniform(0, 1e-4)]),
            gear_ratio=rng.uniform(1.0, 100.0)))
    arm = robot.dh_arm(links, gravity=(0.0, 0.0, -9.81), convention=convention)
    _assert_spd_at_random_q(arm, rng)


@BUILDS
@given(n=st.integers(1, 3), seed=st.integers(0, 2 ** 32 - 1))
def test_random_serial_chains_have_spd_M(n, seed):
    """General chains: random origins (any rotation), random axes, revolute and prismatic joints."""
    rng = random.Random(seed)
    joints, bodies = [], []
    for i in range(n):
        origin = transform([rng.uniform(-0.5, 0.5) for _ in range(3)], [rng.uniform(-math.pi, math.pi) for _ in range(3)])
        axis = [rng.uniform(-1, 1) for _ in range(3)]
        if max(abs(a) for a in axis) < 0.1:
            axis[0] = 1.0
        joints.append(Joint(f"j{i}", rng.choice(["revolute", "revolute", "prismatic"]), origin, tuple(axis),
                            armature=rng.choice([0.0, rng.uniform(0, 0.01)])))
        m = rng.uniform(0.1, 20.0)
        bodies.append(Body(f"b{i}", m, tuple(rng.uniform(-0.3, 0.3) for _ in range(3)), _box_inertia(rng, m)))
    chain = SerialChain(tuple(joints), tuple(bodies), gravity=(0.0, 0.0, -9.81), name="hchain")
    _assert_spd_at_random_q(robot.from_chain(chain), rng)


# ---------------------------------------------------------------------------------------------
# invalid values: always a ModelError naming the argument

_NOT_NUMBERS = [None, True, False, "1.0", "abc", b"1", 1j, {}, {"x": 1.0}, object(), [1.0, "2"], [[1.0], 2.0]]
_NON_FINITE = [math.nan, math.inf, -math.inf]


def _beyond():
    """Finite numbers beyond MODEL_BOUND (floats and ints, up to 400 digits), either sign."""
    big_float = st.floats(min_value=MODEL_BOUND * (1 + 1e-9), max_value=1e308)
    big_int = st.integers(min_value=int(MODEL_BOUND) + 1, max_value=10 ** 400)
    return st.tuples(st.one_of(big_float, big_int), st.booleans()).map(lambda t: -t[0] if t[1] else t[0])


def bad(kind: str):
    """A value that is invalid for a field of ``kind``: "signed" (any finite |x| <= 1e6 is fine),
    "nonneg" (0 <= x <= 1e6) or "positive" (0 < x <= 1e6).  The class of bad value is drawn first,
    uniformly, so that few examples still reach every class."""
    classes = [st.sampled_from(_NOT_NUMBERS), st.sampled_from(_NON_FINITE), _beyond()]
    if kind in ("nonneg", "positive"):
        classes.append(st.floats(min_value=-1e308, max_value=-1e-300))
    if kind == "positive":
        classes.append(st.sampled_from([0.0, -0.0, 0]))
    return st.sampled_from(range(len(classes))).flatmap(lambda i: classes[i])


def _bad_vector(kind: str, n: int):
    """A length-n vector of valid numbers with one entry replaced by a bad one, or a bad scalar."""
    return st.booleans().flatmap(lambda scalar: bad(kind).filter(lambda v: not isinstance(v, (list, dict))) if scalar
                                 else st.tuples(st.integers(0, n - 1), bad(kind)).map(
                                     lambda t: [t[1] if i == t[0] else 0.5 for i in range(n)]))


def _raises_naming(name: str, call):
    with pytest.raises(ModelError) as info:
        call()
    assert str(info.value).startswith(f"{name}: "), str(info.value)


@CHECKS
@given(which=st.sampled_from(["masses", "lengths", "gravity"]), data=st.data())
def test_planar_arm_rejects_any_bad_value(which, data):
    kind = {"masses": "positive", "lengths": "positive", "gravity": "signed"}[which]
    kwargs = {"masses": [1.0, 2.0], "lengths": [0.5, 0.4], "gravity": (0.0, -9.81)}
    kwargs[which] = data.draw(_bad_vector(kind, 2), label=which)
    _raises_naming(which, lambda: robot.planar_arm(**kwargs))


_DH_FIELDS = {"d": "signed", "a": "signed", "alpha": "signed", "offset": "signed", "gear_ratio": "signed",
              "mass": "nonneg", "motor_inertia": "nonneg", "com": "signed3", "inertia": "nonneg3"}


@CHECKS
@given(field=st.sampled_from(sorted(_DH_FIELDS)), data=st.data())
def test_dh_link_rejects_any_bad_value(field, data):
    kind = _DH_FIELDS[field]
    value = data.draw(_bad_vector(kind[:-1], 3) if kind.endswith("3") else bad(kind), label=field)
    kwargs = {"d": 0.1, "a": 0.5, "alpha": 0.0, "mass": 1.0, field: value}
    _raises_naming(f"DHLink.{field}", lambda: robot.DHLink(**kwargs))


_CHAIN_CALLS = {
    "body b: mass": ("nonneg", lambda v: Body("b", v)),
    "body b: com": ("signed3", lambda v: Body("b", 1.0, v)),
    "body b: inertia": ("nonneg3", lambda v: Body("b", 1.0, (0, 0, 0), v)),
    "joint j: armature": ("nonneg", lambda v: Joint("j", armature=v)),
    "joint j: axis": ("signed3", lambda v: Joint("j", axis=v)),
    "gravity": ("signed3", lambda v: SerialChain((Joint("a"),), (Body("x", 1.0),), gravity=v)),
    "friction.coulomb": ("nonneg3", lambda v: robot.Friction(v, (0.0, 0.0, 0.0))),
    "friction.viscous": ("nonneg3", lambda v: robot.Friction((0.0, 0.0, 0.0), v)),
    "friction.width": ("positive", lambda v: robot.Friction((0.0,), (0.0,), "tanh", v)),
    "payload": ("nonneg", lambda v: robot.paper_arm(v)),
}


@CHECKS
@given(name=st.sampled_from(sorted(_CHAIN_CALLS)), data=st.data())
def test_chain_parts_reject_any_bad_value(name, data):
    kind, call = _CHAIN_CALLS[name]
    value = data.draw(_bad_vector(kind[:-1], 3) if kind.endswith("3") else bad(kind), label=name)
    _raises_naming(name, lambda: call(value))


def _toml(value) -> str:
    """A TOML value (the subset the strategies below produce)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"


def _toml_bad(kind: str):
    """Bad values TOML can hold: strings, booleans, arrays, tables, non-finite, huge or negative numbers."""
    numbers = [st.sampled_from(_NON_FINITE), _beyond()]
    if kind in ("nonneg", "positive"):
        numbers.append(st.floats(min_value=-1e308, max_value=-1e-300))
    things = st.sampled_from([True, "1.0", [], [1.0], {"x": 1.0}])
    return st.one_of(*numbers, things)


_FILE_KEYS = {"d": "signed", "a": "signed", "alpha": "signed", "offset": "signed", "mass": "nonneg",
              "motor_inertia": "nonneg", "gear_ratio": "signed", "coulomb": "nonneg", "viscous": "nonneg"}


@CHECKS
@given(key=st.sampled_from(sorted(_FILE_KEYS)), row=st.integers(0, 1), data=st.data())
def test_robot_files_reject_any_bad_value(tmp_path_factory, key, row, data):
    value = data.draw(_toml_bad(_FILE_KEYS[key]), label=key)
    rows = [{"d": 0.1, "a": 0.5, "alpha": 0.0, "mass": 1.0}, {"d": 0.0, "a": 0.4, "alpha": 0.0, "mass": 2.0}]
    rows[row][key] = value
    text = 'name = "h"\n' + "".join("[[dh]]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in r.items()) for r in rows)
    path = tmp_path_factory.mktemp("rf") / "arm.toml"
    path.write_text(text)
    _raises_naming(f"arm.toml: dh[{row}].{key}", lambda: read_robot_file(path))
