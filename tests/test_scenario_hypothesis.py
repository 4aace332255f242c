"""Property tests of the scenario parser (hypothesis, derandomised): documents built from valid
pieces parse (and round-trip through TOML); a document with one invalid piece raises ConfigError
naming that piece's key, never another exception."""
import math
import random
import re
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fnnsmc_cg import scenarios
from fnnsmc_cg.scenarios import Scenario, load_scenario, scenario_from_dict
from symbolic.errors import ConfigError

#: Derandomised (the same examples every run), no example database, no deadline (the machine is shared).
FAST = settings(derandomize=True, database=None, deadline=None, max_examples=60,
                suppress_health_check=[HealthCheck.too_slow])

#: Numbers the documents use besides uniform ones: signed zero, the smallest normal and subnormal,
#: the bounds of MAX_MAGNITUDE themselves.
_EDGE = [0.0, -0.0, 2.2250738585072014e-308, 5e-324, -scenarios.MAX_MAGNITUDE, scenarios.MAX_MAGNITUDE]
#: Descriptions: quotes, backslashes, control characters, non-ASCII (the TOML writer must escape them).
_TEXTS = ["", "plain", 'a "quoted" \\ path', "tab\there", "line\nbreak\r", "\x00\x08\x1f\x7f", "é ü 漢字 🙂"]


@st.composite
def valid_docs(draw):
    """A scenario table in the TOML layout, every piece valid (n = 1..4 joints, paper arm or none).

    Hypothesis draws the structure (joint count, which optional pieces, a seed); the numbers come from
    a PRNG seeded by it (uniform, or an edge value), which keeps an example to a handful of draws.
    """
    n = draw(st.integers(1, 4))
    flags = draw(st.integers(0, (1 << 12) - 1))
    rng = random.Random(draw(st.integers(0, 2 ** 32 - 1)))

    def on(bit):
        return bool(flags >> bit & 1)

    def num():
        return rng.choice(_EDGE) if rng.random() < 0.15 else rng.uniform(-50.0, 50.0)

    def nonneg():
        return abs(num())

    doc = {"q0": [num() for _ in range(n)]}
    if on(0):
        doc["qdot0"] = [num() for _ in range(n)]
    if on(1):
        doc["duration"] = rng.uniform(0.01, 100.0)
    if on(2):
        doc["payload"] = nonneg()
    if on(3):
        doc["name"] = rng.choice(["a", "case_1", "Z9_x_y", "nominal"])
    if on(4):
        doc["description"] = rng.choice(_TEXTS)
    if on(5):
        fr = {}
        if on(6):
            fr["coulomb"] = [nonneg() for _ in range(n)]
        if on(7):
            fr["viscous"] = [nonneg() for _ in range(n)]
        if on(8):
            fr["model"] = rng.choice(["sign", "tanh", "none"])
        doc["friction"] = fr
    refs = []
    for _ in range(n):
        r = {}
        if rng.random() < 0.5:
            r["offset"] = num()
        terms = [{"amplitude": num(), "omega": num()} for _ in range(rng.randint(0, 3))]
        for t in terms:
            if rng.random() < 0.5:
                t["phase"] = num()
        if terms or rng.random() < 0.5:
            r["terms"] = terms
        refs.append(r)
    doc["reference"] = refs
    dists = []
    for _ in range(rng.randint(0, 3) if on(9) else 0):
        d = {"amplitude": [num() for _ in range(n)]}
        if rng.random() < 0.5:
            d["kind"] = rng.choice(["sin", "constant"])
        for key in ("omega", "phase"):
            if rng.random() < 0.5:
                d[key] = num()
        if rng.random() < 0.5:
            d["start"] = nonneg()
        if rng.random() < 0.5:
            d["end"] = d.get("start", 0.0) + rng.uniform(0.01, 10.0)
        dists.append(d)
    if dists or on(10):
        doc["disturbance"] = dists
    return doc


def _leaves(doc):
    """``[(path, key text, lower bound)]`` of every number of ``doc``; bound None, 0 (>= 0) or "end"."""
    out = []

    def visit(node, path, text, bound):
        if isinstance(node, dict):
            for k, v in node.items():
                b = 0.0 if k in ("payload", "coulomb", "viscous", "start", "duration") else \
                    ("end" if k == "end" else None)
                visit(v, path + (k,), f"{text}.{k}" if text else k, b)
        elif isinstance(node, list):
            for i, v in enumerate(node):
                visit(v, path + (i,), f"{text}[{i}]", bound)
        elif isinstance(node, float):
            out.append((path, text, bound))
    visit(doc, (), "", None)
    return out


def _set(doc, path, value):
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _delete(doc, path):
    node = doc
    for k in path[:-1]:
        node = node[k]
    del node[path[-1]]


#: Values no number of a scenario accepts: non-finite, beyond MAX_MAGNITUDE (1e308, a 400-digit
#: integer), of the wrong type.
BAD_NUMBERS = [math.nan, math.inf, -math.inf, 1e308, -3e6, 10 ** 400, -(10 ** 30), True, "1.0", [1.0], {"x": 1.0}]


@st.composite
def invalid_docs(draw):
    """``(doc, key)``: a valid document with one piece made invalid, and the key the error must name."""
    doc = draw(valid_docs())
    n = len(doc["q0"])
    kind = draw(st.sampled_from(["number", "negative", "unknown_key", "missing", "table_type", "list_type",
                                 "length", "name", "choice", "end", "too_many"]))
    if kind in ("number", "negative"):
        leaves = _leaves(doc)
        if kind == "negative":
            leaves = [leaf for leaf in leaves if leaf[2] == 0.0] or leaves
        path, text, bound = draw(st.sampled_from(leaves))
        if kind == "negative" and bound == 0.0:
            value = -draw(st.floats(0.01, 10.0))
        else:
            value = draw(st.sampled_from(BAD_NUMBERS))
        _set(doc, path, value)
        return doc, text
    if kind == "unknown_key":
        where = draw(st.sampled_from(["", "reference"] + (["friction"] if "friction" in doc else [])))
        if where == "":
            doc["speed"] = 1.0
            return doc, "speed"
        if where == "friction":
            doc["friction"]["gain"] = 1.0
            return doc, "friction.gain"
        i = draw(st.integers(0, n - 1))
        doc["reference"][i]["amp"] = 1.0
        return doc, f"reference[{i}].amp"
    if kind == "missing":
        choices = [("q0",), ("reference",)]
        choices += [("reference", i, "terms", k, key) for i, r in enumerate(doc["reference"])
                    for k in range(len(r.get("terms", []))) for key in ("amplitude", "omega")]
        choices += [("disturbance", i, "amplitude") for i in range(len(doc.get("disturbance", [])))]
        path = draw(st.sampled_from(choices))
        _delete(doc, path)
        return doc, "".join(f"[{k}]" if isinstance(k, int) else (f".{k}" if j else k) for j, k in enumerate(path))
    if kind == "table_type":
        key = draw(st.sampled_from(["friction", "reference", "disturbance"]))
        doc[key] = draw(st.sampled_from([3, "x", 1.5] + ([{}] if key != "friction" else [[]])))
        return doc, key
    if kind == "list_type":
        key = draw(st.sampled_from(["q0", "qdot0"]))
        doc[key] = draw(st.sampled_from([0.1, "0.1", {"a": 1.0}]))
        return doc, key
    if kind == "length":
        key = draw(st.sampled_from(["qdot0", "reference"] + (["disturbance"] if doc.get("disturbance") else [])))
        if key == "disturbance":
            doc["disturbance"][0]["amplitude"] = doc["disturbance"][0]["amplitude"] + [0.0]
            return doc, r"disturbance[0].amplitude"
        doc[key] = ([0.0] * (n + 1)) if key == "qdot0" else doc["reference"] + [{}]
        return doc, key
    if kind == "name":
        doc["name"] = draw(st.sampled_from(["1abc", "a__b", "trailing_", "", 3, "na-me", "x" * 0 + "é"]))
        return doc, "name"
    if kind == "choice":
        if draw(st.booleans()) or not doc.get("disturbance"):
            doc.setdefault("friction", {})["model"] = draw(st.sampled_from(["viscous", "", 1, ["sign"]]))
            return doc, "friction.model"
        doc["disturbance"][0]["kind"] = draw(st.sampled_from(["square", "SIN", 0, None]))
        return doc, "disturbance[0].kind"
    if kind == "end":
        doc["disturbance"] = [{"amplitude": [1.0] * n, "start": 2.0, "end": draw(st.floats(-1.0, 2.0))}]
        return doc, "disturbance[0].end"
    # too_many: one term past the limit
    if draw(st.booleans()):
        doc["disturbance"] = [{"amplitude": [1.0] * n}] * (scenarios.MAX_TERMS + 1)
        return doc, "disturbance"
    doc["reference"][0]["terms"] = [{"amplitude": 0.1, "omega": 1.0}] * (scenarios.MAX_TERMS + 1)
    return doc, "reference[0].terms"


@pytest.mark.slow
@settings(FAST, max_examples=40)  # the invalid documents below start from valid ones too
@given(valid_docs())
def test_valid_documents_parse_and_round_trip(doc):
    sc = scenario_from_dict(doc)
    assert isinstance(sc, Scenario) and sc.n == len(doc["q0"])
    assert sc.q0 == tuple(doc["q0"])
    assert len(sc.disturbances) == len(doc.get("disturbance", []))
    # the TOML text of the scenario reads back to an equal scenario
    assert scenario_from_dict(tomllib.loads(sc.to_toml())) == sc


@pytest.mark.slow
@FAST
@given(invalid_docs())
def test_one_invalid_piece_is_a_config_error_naming_its_key(case):
    doc, key = case
    with pytest.raises(ConfigError) as info:
        scenario_from_dict(doc)
    msg = str(info.value)
    # the message starts with the key (or names it for a structural error: "q0: expected ...")
    assert msg.startswith(key + ":") or msg.startswith(key + "[") or msg.startswith(key + "."), (key, msg)
    assert len(msg) < 400, msg  # short: a 400-digit integer or a long list is cut in the message


#: Text pieces that a TOML document may contain: each is valid TOML or not, a valid scenario piece or not.
_TEXT_PIECES = ["duration = 1e999\n", "duration = 5.0\n", "payload = 1e308\n", f"payload = {'9' * 400}\n",
                f"payload = {'9' * 5000}\n", "payload = 0.5\n", "q9 = 1\n", "description = \"ok\"\n",
                "name = \"x\"\nname = \"y\"\n", "[friction]\nmodel = \"tanh\"\n", "[friction]\ncoulomb = [1e7, 0.5]\n",
                "x = " + "[" * 3000 + "]" * 3000 + "\n", "= 3\n", "description = \"\\ud800\"\n",
                "[[disturbance]]\namplitude = [1.0, 1.0]\nomega = 1e308\n",
                "[[disturbance]]\namplitude = [nan, 1.0]\n", "[[disturbance]]\namplitude = [1.0, 1.0]\nend = -1\n"]


@pytest.mark.slow
@settings(derandomize=True, database=None, deadline=None, max_examples=25,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.lists(st.sampled_from(_TEXT_PIECES), max_size=3))
def test_toml_text_gives_a_scenario_or_a_config_error(tmp_path, pieces):
    body = "q0 = [0.1, -0.1]\n" + "".join(p for p in pieces if not p.startswith("[")) + \
        "".join(p for p in pieces if p.startswith("[")) + \
        "[[reference]]\nterms = [{amplitude = 0.5, omega = 3.0}]\n" * 2
    path = tmp_path / "case.toml"
    path.write_text(body)
    try:
        sc = load_scenario(path)
    except ConfigError as err:
        msg = str(err)
        assert re.match(r"(scenario|duration|payload|q9|name|friction|disturbance|description)\b", msg), msg
        assert "\n" not in msg or "TOML" in msg
        return
    assert isinstance(sc, Scenario)
    assert all(p in ("duration = 5.0\n", "payload = 0.5\n", "description = \"ok\"\n",
                     "[friction]\nmodel = \"tanh\"\n") for p in pieces), pieces
