"""The measured tables of generated/README.md are written by the tools (issue 24, item 6): each is
marked with its bundles and the command that wrote it (``python -m codegen.tables --update``), and
a fresh measurement of the PID float bundle (cheap to build and run) gives its rows."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from codegen.cross import arm_toolchain_available
from codegen.pil import pil_available
from codegen.tables import TABLE_KINDS, measure, tables_in, update
from symbolic.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "generated" / "README.md"
COMMAND = "python -m codegen.tables --update generated/README.md"


def _rows(table: str) -> list:
    return [ln for ln in table.strip().splitlines() if ln.startswith("| ") and not ln.startswith("| bundle ")]


def test_the_readme_tables_are_marked_with_their_command_and_bundles():
    found = {kind: (labels, command, table) for kind, labels, command, table in tables_in(README.read_text())}
    assert set(found) == set(TABLE_KINDS)
    for kind, (labels, command, table) in found.items():
        assert command == COMMAND, kind
        assert table.startswith(TABLE_KINDS[kind] + "\n"), kind
        assert [r.split(" | ")[0][2:] for r in _rows(table)] == labels, kind     # one row per bundle, in order
        for lab in labels:
            assert (README.parent / lab / "Makefile").is_file(), lab


def test_update_needs_a_marked_table(tmp_path):
    r = tmp_path / "README.md"
    r.write_text("| bundle | typed by hand |\n|---|---|\n| pid/float | 1 |\n")   # the mutation: no marker
    with pytest.raises(ConfigError, match="readme: expected a marked table"):
        update(r, check=True)
    with pytest.raises(ConfigError, match="only: expected one of sizes, pil"):
        update(README, only="speed", check=True)


@pytest.mark.slow
@pytest.mark.skipif(not arm_toolchain_available(), reason="needs arm-none-eabi-gcc")
def test_a_fresh_measurement_gives_the_readme_rows_and_a_stale_row_is_found(tmp_path):
    found = {kind: table for kind, _, _, table in tables_in(README.read_text())}
    src = README.parent / "pid" / "float"
    kinds = ["sizes"] + (["pil"] if pil_available() else [])
    for kind in kinds:
        want = [r for r in _rows(found[kind]) if r.startswith("| pid/float |")]
        got = _rows(measure(kind, [src], ["pid/float"]))
        assert got == want, kind
    # the mutation: a README whose row is off by one byte is found stale, and --update rewrites it
    shutil.copytree(src, tmp_path / "pid" / "float", ignore=shutil.ignore_patterns("build"))
    row = [r for r in _rows(found["sizes"]) if r.startswith("| pid/float |")][0]
    cells = row.split(" | ")
    cells[1] = str(int(cells[1]) + 1)
    marker = "<!-- table sizes pid/float: written by python -m codegen.tables --update README.md -->\n"
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n{marker}{TABLE_KINDS['sizes']}\n{' | '.join(cells)}\n<!-- end of table sizes -->\n")
    assert update(readme, check=True) == ["sizes"] and " | ".join(cells) in readme.read_text()   # nothing written
    assert update(readme) == ["sizes"]
    assert row in readme.read_text() and " | ".join(cells) not in readme.read_text()
