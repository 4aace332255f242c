"""Fuzzing the scenario tables [sensing], [actuation], [model_error], [limits] (issue 25: the new
inputs of the other issues are fuzzed like the existing parsers): any value of any key gives a
scenario or one ConfigError that names the table and the key, never another exception."""
from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fnnsmc_cg.scenarios import Scenario, scenario_from_dict
from fnnsmc_cg.sim import effects
from symbolic.errors import ConfigError, ModelError

FUZZ = settings(derandomize=True, database=None, deadline=None, max_examples=60,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
TABLES = {"sensing": effects._SENSING_KEYS, "actuation": effects._ACTUATION_KEYS,
          "model_error": effects._MODEL_ERROR_KEYS, "limits": effects._LIMIT_KEYS}
KEYS = [(t, k) for t, ks in TABLES.items() for k in ks]
NUMBERS = st.one_of(st.integers(-10 ** 9, 10 ** 9), st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0, 1, 2, -1, 1e-300, 1e300, 0.5, 4096]))
JUNK = st.one_of(NUMBERS, st.booleans(), st.text(alphabet="abc-_ .x", max_size=8),
                 st.lists(NUMBERS, max_size=3), st.dictionaries(st.sampled_from(["a", "b"]), NUMBERS, max_size=2),
                 st.sampled_from(["exact", "difference", "filter", "observer"]))


def _parse(table, key, value):
    return scenario_from_dict({"base": "nominal", table: {key: value}})


@pytest.mark.slow
@FUZZ
@given(tk=st.sampled_from(KEYS), value=JUNK)
def test_any_value_is_a_scenario_or_names_its_key(tk, value):
    table, key = tk
    try:
        sc = _parse(table, key, value)
    except (ConfigError, ModelError) as err:
        msg = str(err)
        assert "\n" not in msg
        assert msg.startswith((f"{table}.{key}", f"{table}:", f"{key}:", f"{table}.")), msg
        return
    assert isinstance(sc, Scenario)
    parsed = getattr(sc, table)     # a parsed table, or None where the value switched the effect off
    assert parsed is None or type(parsed).__name__ in ("Sensing", "Actuation", "ModelErrorSpec", "JointLimits")


@FUZZ
@given(table=st.sampled_from(sorted(TABLES)), key=st.text(alphabet="abcdefgh_", min_size=1, max_size=10))
def test_an_unknown_key_is_named(table, key):
    if key in TABLES[table]:
        return
    with pytest.raises(ConfigError) as err:
        _parse(table, key, 1.0)
    assert key in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("table, key, value", [
    ("sensing", "encoder", -4096), ("sensing", "noise", math.inf), ("sensing", "delay", -1),
    ("sensing", "velocity", "kalman"), ("actuation", "lag", -0.1), ("model_error", "inertial", math.nan),
])
def test_known_bad_values_are_refused(table, key, value):
    with pytest.raises(ConfigError, match=rf"^{table}\.{key}"):
        _parse(table, key, value)
