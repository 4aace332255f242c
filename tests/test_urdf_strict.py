"""URDFs are parsed strictly (issue 25, item 8): a truncated or malformed file is refused in one
line (no recovery parsing into a shorter robot), no library log line reaches stderr, and an empty
``<geometry>`` or an entity in a mesh file name is a ModelError, not a traceback."""
from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("yourdfpy")

from fnnsmc_cg import cli  # noqa: E402
from symbolic.errors import ModelError  # noqa: E402
from symbolic.model.urdf import from_urdf  # noqa: E402

GOOD = (Path(__file__).resolve().parent / "data" / "paper_arm.urdf").read_text()
VISUAL = '<visual><geometry>{}</geometry></visual>'


def _with_visual(geometry: str, doctype: str = "") -> str:
    text = GOOD.replace('<link name="link2">', '<link name="link2">' + VISUAL.format(geometry))
    return text.replace('<?xml version="1.0"?>', '<?xml version="1.0"?>' + doctype)


CASES = {
    "truncated-before-a-joint": (GOOD[:GOOD.index('<joint name="joint2"')], "malformed XML"),
    "empty-geometry": (_with_visual(""), "could not read"),
    "entity-in-a-mesh-name": (_with_visual('<mesh filename="&arm;.stl"/>', '<!DOCTYPE robot [<!ENTITY arm "x">]>'),
                              "a DOCTYPE or an entity is not accepted"),
    "undefined-entity": (_with_visual('<mesh filename="&arm;.stl"/>'), "malformed XML"),
    "not-a-robot": ('<?xml version="1.0"?><model name="x"/>', "expected the root element <robot>"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_malformed_urdf_is_refused_quietly(case, tmp_path, capfd):
    text, match = CASES[case]
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    with pytest.raises(ModelError, match=rf"^path: could not read .*arm\.urdf.*{match}" if match != "could not read"
                       else r"^path: could not read .*arm\.urdf' as URDF"):
        from_urdf(path)
    assert capfd.readouterr().err == ""          # no parser or yourdfpy log line


def test_the_cli_refuses_a_truncated_urdf_in_one_line(tmp_path, capfd):
    path = tmp_path / "arm.urdf"
    path.write_text(CASES["truncated-before-a-joint"][0])
    rc = cli.main(["simulate", "--controller", "pid", "--robot", str(path), "--duration", "0.01"])
    err = capfd.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "malformed XML" in err, err


def test_a_good_urdf_still_loads():
    arm = from_urdf(Path(__file__).resolve().parent / "data" / "paper_arm.urdf")
    assert arm.n == 2
