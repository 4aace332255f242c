"""The one JSON rule (symbolic/jsonable.py)."""
from __future__ import annotations

import json
import math
import os
import stat
from fractions import Fraction

import numpy as np
import pytest

from symbolic.jsonable import dumps, from_jsonable, jsonable, write_json


def test_encoding_of_every_kind():
    obj = {1: (np.float64(0.5), np.int64(3), np.bool_(True)), "a": np.array([[1.0, np.inf], [-np.inf, np.nan]]),
           "f": Fraction(1, 4), "none": None, "s": "inf-text"}
    out = jsonable(obj)
    assert out == {"1": [0.5, 3, True], "a": [[1.0, "inf"], ["-inf", "nan"]], "f": 0.25, "none": None,
                   "s": "inf-text"}
    assert type(out["1"][1]) is int and type(out["1"][2]) is bool


def test_strict_json_and_round_trip():
    text = dumps({"x": [math.inf, -math.inf, math.nan, 1.5]})
    assert "Infinity" not in text and "NaN" not in text
    back = from_jsonable(json.loads(text))["x"]
    assert back[0] == math.inf and back[1] == -math.inf and math.isnan(back[2]) and back[3] == 1.5


def test_objects_with_to_dict():
    class R:
        def to_dict(self):
            return {"v": np.float32(2.0), "w": math.inf}

    assert jsonable([R()]) == [{"v": 2.0, "w": "inf"}]


def test_write_json_is_atomic_and_keeps_usual_permissions(tmp_path):
    p = write_json(tmp_path / "a.json", {"k": math.nan})
    assert json.loads(p.read_text()) == {"k": "nan"}
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask
    with pytest.raises(TypeError):
        write_json(tmp_path / "b.json", {"k": object()})
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.json"]  # no half-written or temporary file left


def test_write_json_writes_into_a_fifo_and_never_renames_over_it(tmp_path):
    """A path that is not a regular file (a FIFO here; /dev/null, a device as root) is written into:
    an atomic rename would replace it (as root, the device itself)."""
    import os
    import stat
    import threading

    from symbolic.jsonable import write_json
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo, encoding="utf-8").read()))
    reader.start()
    write_json(fifo, {"a": float("inf")})
    reader.join(timeout=10)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert got == ['{\n  "a": "inf"\n}\n']
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe.json"]   # no temporary file left
