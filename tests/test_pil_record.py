"""The PIL measurement record and the execution-time clause of the controller headers (codegen.measured).

The headers of ``generated/`` state the worst-case step of the checked-in record's entry for
exactly their code; a record for other code (a changed key) makes the header say "not measured";
a fresh PIL run of ``generated/pid/float`` gives its entry (QEMU's ``-icount`` is deterministic).
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from codegen import measured
from codegen.cross import arm_toolchain_available
from codegen.pil import pil_available
from codegen.tables import main as tables_main
from symbolic.errors import ConfigError

GENERATED = Path(__file__).resolve().parents[1] / "generated"
BUNDLES = {"paper/float": "paper_fnnsmc", "paper/double": "paper_fnnsmc", "pid/float": "paper_pid",
           "pid/double": "paper_pid"}

needs_pil = pytest.mark.skipif(
    not arm_toolchain_available() or not pil_available(),
    reason="processor-in-the-loop needs qemu-system-arm, arm-none-eabi-gcc, cc and make "
           "(apt-get install qemu-system-arm gcc-arm-none-eabi libnewlib-arm-none-eabi, as root)")

ENTRY = {"key": "0123456789abcdef", "bundle": "x/float", "controller": "x", "precision": "float",
         "banner_sha256": {}, "instructions_at": [[0.5, 1200], [250.0, 1234], [1.0e4, 1190]],
         "closed_loop": {"steps": 200, "min": 1100, "mean": 1150, "max": 1201},
         "worst": {"instructions": 1234, "angle": 250.0},
         "stack": {"step": 300, "step_huge_angles": 320, "program": 500},
         "command": "make -f pil.mk pil PIL_DURATION=0.2", "machine": "QEMU mps2-an386", "qemu": "9.9.9",
         "toolchain": "arm-none-eabi-gcc 99.1", "date": "2026-01-02"}


def _flat(header: str) -> str:
    """The header's comment text as one line (the clause is wrapped)."""
    return re.sub(r"\s*\n \* ", " ", header)


def _header(label: str) -> str:
    return (GENERATED / label / "controller" / f"{BUNDLES[label]}.h").read_text()


def test_clause_follows_the_entry():
    text = _flat(measured.header_clause(ENTRY["key"], ENTRY, has_pil=True))
    assert ("Execution time: worst-case step measured by PIL: 1,234 instructions at q = 250 rad (QEMU mps2-an386 "
            "9.9.9, arm-none-eabi-gcc 99.1, `make -f pil.mk pil PIL_DURATION=0.2`, 2026-01-02;") in text
    assert "q = 0.5, 250, 10000 rad (1,200, 1,234, 1,190)" in text and "(1,100 to 1,201)" in text
    assert "step stack 320 B" in text and "PIL record key sha256 0123456789abcdef" in text
    # the closed loop's worst step when it is above every angle's
    loop = dict(ENTRY, worst={"instructions": 1300, "angle": None})
    assert "1,300 instructions in the recorded closed loop (200 steps)" in _flat(
        measured.header_clause("k", loop, has_pil=True))
    # not measured: the command, with and without pil.mk
    none = _flat(measured.header_clause("0123456789abcdef", None, has_pil=True))
    assert "Execution time: not measured for this bundle: run `make -f pil.mk pil`" in none
    assert "instructions at q" not in none.split("read its")[0]
    assert "run `python -m codegen.pil DIR`, then `make -f pil.mk pil`" in _flat(
        measured.header_clause("k", None, has_pil=False))
    # every line a comment line within 100 columns but the key line; a command never broken
    clause = measured.header_clause(ENTRY["key"], dict(ENTRY, command="python -m codegen.pil . && " + ENTRY["command"]),
                                    has_pil=True)
    assert all(ln.startswith(" * ") for ln in clause.split("\n"))
    assert "`python -m codegen.pil . && make -f pil.mk pil PIL_DURATION=0.2`" in clause
    assert "*/" not in measured.header_clause("k", dict(ENTRY, qemu="1 */ x"), has_pil=True)


def test_lookup_and_record_file(tmp_path):
    assert measured.lookup("0123456789abcdef", {ENTRY["key"]: ENTRY}) is ENTRY
    assert measured.lookup("fedcba9876543210", {ENTRY["key"]: ENTRY}) is None
    # an entry filed under a key it does not carry is not shown
    assert measured.lookup("fedcba9876543210", {"fedcba9876543210": ENTRY}) is None
    assert measured.load_record(tmp_path / "none.json") == {}
    bad = tmp_path / "bad.json"
    bad.write_text('{"entries": [{"bundle": "x"}]}')
    with pytest.raises(ConfigError, match="record: expected JSON"):
        measured.load_record(bad)
    with pytest.raises(ConfigError, match="PIL record key"):
        measured.header_key("/* no key */")


def test_record_key_covers_the_code_not_the_banner():
    files = {"x.h": "/* Bx1 */\nint x;\n@@PIL_EXECUTION_TIME@@", "x.c": "/* Bx1 */\nint y;\n"}
    pil = {"pil.mk": "all:\n"}
    key = measured.record_key("float", "x", files, pil, banner="Bx1")
    assert re.fullmatch(r"[0-9a-f]{16}", key)
    assert measured.record_key("float", "x", {k: v.replace("Bx1", "Bx2") for k, v in files.items()}, pil, "Bx2") == key
    assert measured.record_key("double", "x", files, pil, "Bx1") != key
    assert measured.record_key("float", "y", files, pil, "Bx1") != key
    assert measured.record_key("float", "x", dict(files, **{"x.c": "/* Bx1 */\nint z;\n"}), pil, "Bx1") != key
    assert measured.record_key("float", "x", files, {"pil.mk": "all: x\n"}, "Bx1") != key


@pytest.mark.parametrize("label", sorted(BUNDLES))
def test_checked_in_headers_state_their_entry(label):
    """Each bundle of generated/ has an entry for its key, and its header states that entry."""
    header = _header(label)
    key = measured.header_key(header)
    entry = measured.lookup(key)
    assert entry is not None and entry["bundle"] == label, (
        f"{label}: no PIL record entry for key {key}; after a change of the generated code run "
        f"python -m codegen.tables --record generated/paper/float generated/paper/double generated/pid/float "
        f"generated/pid/double, then fnnsmc-cg codegen --out generated")
    assert measured.header_clause(key, entry, has_pil=label.endswith("float")) in header
    flat = _flat(header)
    assert f"worst-case step measured by PIL: {entry['worst']['instructions']:,} instructions" in flat
    assert entry["worst"]["instructions"] == max([n for _, n in entry["instructions_at"]]
                                                 + [entry["closed_loop"]["max"]])
    assert {0.5, 1.0e4} <= {a for a, _ in entry["instructions_at"]}
    banner = re.search(r"sha256 model (\w+), controller (\w+), parameters (\w+)", header.split("\n", 1)[0])
    assert entry["banner_sha256"] == dict(zip(("model", "controller", "parameters"), banner.groups()))


@pytest.mark.slow
def test_a_record_for_other_code_is_not_shown(monkeypatch):
    """Mutation: the checked-in entry under a changed key -> the header says "not measured"; the
    same entry with another count -> the header states that count; a prefix (other code) -> not measured."""
    from fnnsmc_cg.export import build_bundle
    path = "controller/paper_pid.h"
    real = measured.load_record()
    key = measured.header_key(_header("pid/float"))
    assert build_bundle("pid", "float").files[path] == _header("pid/float")
    changed = {k[::-1]: dict(e, key=k[::-1]) for k, e in real.items()}
    monkeypatch.setattr(measured, "load_record", lambda path=None: changed)
    text = build_bundle("pid", "float").files[path]
    assert "not measured for this bundle: run `make -f pil.mk pil`" in _flat(text)
    assert "measured by PIL" not in text and f"PIL record key sha256 {key}" in text
    more = dict(real, **{key: dict(real[key], worst={"instructions": 98765, "angle": 0.5})})
    monkeypatch.setattr(measured, "load_record", lambda path=None: more)
    assert "measured by PIL: 98,765 instructions at q = 0.5 rad" in _flat(build_bundle("pid", "float").files[path])
    monkeypatch.setattr(measured, "load_record", lambda path=None: real)
    mine = build_bundle("pid", "float", prefix="my_arm").files["controller/my_arm.h"]
    assert "not measured for this bundle" in _flat(mine) and measured.header_key(mine) not in real


def test_tables_record_usage(capsys):
    assert tables_main(["--record"]) == 2
    assert "expected --record DIR" in capsys.readouterr().err
    assert tables_main(["--record", "--update", "README.md", "x"]) == 2
    assert tables_main(["--record", str(GENERATED)]) == 2       # not a bundle
    assert "bundle_dir: expected a bundle" in capsys.readouterr().err


@pytest.mark.slow
@needs_pil
def test_fresh_measurement_equals_the_record(tmp_path):
    """A fresh PIL run of generated/pid/float gives its checked-in entry, which its header states."""
    rec = tmp_path / "record.json"
    rec.write_text(json.dumps({"entries": [dict(ENTRY, bundle="pid/float")]}))   # replaced: same label
    assert tables_main(["--record", "--record-file", str(rec), str(GENERATED / "pid" / "float")]) == 0
    fresh = measured.load_record(rec)
    key = measured.header_key(_header("pid/float"))
    assert list(fresh) == [key]
    checked_in = measured.lookup(key)
    same = ("key", "bundle", "controller", "precision", "banner_sha256", "instructions_at", "closed_loop", "worst",
            "stack", "command", "machine")
    assert {k: fresh[key][k] for k in same} == {k: checked_in[k] for k in same}
    assert f"measured by PIL: {fresh[key]['worst']['instructions']:,} instructions" in _flat(_header("pid/float"))
