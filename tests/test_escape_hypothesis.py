"""Property tests (hypothesis, derandomised) of the new input paths of issue 25: the escapes of
generated text for any text, and the strict URDF parser on every truncation and corruption."""
from __future__ import annotations

import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from codegen import escape
from symbolic.errors import ModelError

FAST = settings(derandomize=True, database=None, deadline=None, max_examples=150,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
#: Any text, with the characters that matter drawn often.
TEXT = st.text(alphabet=st.one_of(st.sampled_from(list("*/\\\"?$#()\n\r\t\x00\x7f\x85\u2028\u2029 ")),
                                  st.characters()), max_size=40)


def _decode_c_string(lit: str) -> bytes:
    """An independent reading of the C string literals c_string writes (its escapes only)."""
    assert lit[0] == lit[-1] == '"'
    out, i, body = bytearray(), 0, lit[1:-1]
    while i < len(body):
        ch = body[i]
        assert ch.isascii() and ch.isprintable() and ch != '"'
        if ch != "\\":
            out += ch.encode()
            i += 1
        elif re.match(r"[0-7]{3}", body[i + 1:i + 4]):
            out.append(int(body[i + 1:i + 4], 8))
            i += 4
        else:
            assert body[i + 1] in '\\"?'
            out += body[i + 1].encode()
            i += 2
    return bytes(out)


@FAST
@given(TEXT)
def test_escapes_hold_for_any_text(text):
    c = escape.c_comment(text)
    m = escape.makefile_comment(text)
    for out in (c, m):
        assert out.isascii() and out.isprintable() and not out.endswith("\\")
    assert "*/" not in c and "/*" not in c
    assert "??/" not in escape.c_string(text)              # no trigraph of a backslash
    assert _decode_c_string(escape.c_string(text)) == text.encode("utf-8", errors="surrogatepass")
    if text.isascii() and text.isprintable() and "*/" not in text and "/*" not in text and not text.endswith("\\"):
        assert c == text                                    # plain text is unchanged


GOOD = (Path(__file__).resolve().parent / "data" / "ur5.urdf").read_bytes()
END = GOOD.rindex(b"</robot>") + len(b"</robot>")       # a prefix shorter than this is not a document


@pytest.fixture(scope="module")
def parser():
    pytest.importorskip("yourdfpy")
    from symbolic.model.urdf import from_urdf
    return from_urdf


@pytest.mark.slow
@FAST
@given(cut=st.integers(0, END - 1), flip=st.one_of(st.none(), st.tuples(st.integers(0, len(GOOD) - 1),
                                                                               st.integers(0, 255))))
def test_a_truncated_or_corrupted_urdf_is_a_model_error(parser, tmp_path_factory, capfd, cut, flip):
    """Every prefix of a URDF (cut anywhere before its end) is refused; a flipped byte is refused or
    gives a robot; never another exception, never a line on stderr."""
    data = bytearray(GOOD[:cut] if flip is None else GOOD)
    if flip is not None:
        data[flip[0]] = flip[1]
    path = tmp_path_factory.mktemp("u") / "arm.urdf"
    path.write_bytes(bytes(data))
    try:
        arm = parser(path)
    except ModelError as err:
        assert "\n" not in str(err)
    else:
        assert flip is not None and arm.n >= 1                # a prefix is never a (shorter) robot
    assert capfd.readouterr().err == ""
