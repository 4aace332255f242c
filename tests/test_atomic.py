"""Atomic outputs (issue 13): a figure is written to a temporary name and renamed; ``paper`` stages
its whole output and moves it into ``--out`` only at the end, so a failed run leaves nothing of its own."""
import errno
import os
import stat

import pytest
from matplotlib.figure import Figure

from fnnsmc_cg import checks, cli
from fnnsmc_cg.report import paper, plots
from symbolic.errors import ConfigError


def _figure():
    fig = Figure(figsize=(1, 1))
    fig.subplots().plot([0, 1], [0, 1])
    return fig


def test_save_png_replaces_the_file_whole(tmp_path):
    path = tmp_path / "f.png"
    path.write_bytes(b"old")
    assert plots.save_png(_figure(), path, dpi=20) == path
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png"]  # no temporary file left
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask


def test_save_png_that_fails_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "f.png"
    path.write_bytes(b"old")
    fig = _figure()

    def full_disk(*args, **kw):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(fig, "savefig", full_disk)
    with pytest.raises(OSError, match="No space left") as info:
        plots.save_png(fig, path)
    assert info.value.filename == str(path)  # the CLI can name the option
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png"]


def test_save_png_checks_the_extension_first(tmp_path):
    with pytest.raises(ConfigError, match=r"path: expected a file name ending in \.png"):
        plots.save_png(_figure(), tmp_path / "f.svg")
    assert list(tmp_path.iterdir()) == []


# -- paper: stage, then move ----------------------------------------------------------------------------------------
def _write_some(out):
    """A stand-in for the job: a few files and a sub-directory, like checks.json and c/."""
    (out / "c").mkdir()
    (out / "c" / "main.c").write_text("int main(void) { return 0; }\n")
    (out / "report.md").write_text("new report\n")
    return paper.PaperRun(out=out, files=[out / "report.md"], timings={"total": 0.0})


@pytest.mark.parametrize("exc", [ConfigError("duration: boom"), KeyboardInterrupt(), OSError(errno.ENOSPC, "full")])
def test_a_failed_paper_leaves_nothing(exc, tmp_path, monkeypatch):
    def half_then_fail(out, backend, duration, log):
        _write_some(out)
        raise exc
    monkeypatch.setattr(paper, "_run_into", half_then_fail)
    out = tmp_path / "a" / "b" / "out"
    with pytest.raises(type(exc)):
        paper.run_paper(out)
    assert list(tmp_path.iterdir()) == []  # not even the parents of --out


def test_a_failed_paper_leaves_an_existing_out_as_it_was(tmp_path, monkeypatch):
    out = tmp_path / "out"
    (out / "c").mkdir(parents=True)
    (out / "c" / "old.c").write_text("old")
    (out / "report.md").write_text("old report\n")
    (out / "notes.txt").write_text("the user's")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def half_then_fail(out_, backend, duration, log):
        _write_some(out_)
        raise ConfigError("boom")
    monkeypatch.setattr(paper, "_run_into", half_then_fail)
    with pytest.raises(ConfigError, match="boom"):
        paper.run_paper(out)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert sorted(p.name for p in out.iterdir()) == ["c", "notes.txt", "report.md"]  # no staging directory left


def test_a_paper_run_moves_its_output_into_place(tmp_path, monkeypatch):
    out = tmp_path / "out"
    (out / "c").mkdir(parents=True)
    (out / "c" / "main.c").write_text("from an older run")
    (out / "c" / "mine.c").write_text("the user's, in c/")
    (out / "notes.txt").write_text("the user's")
    (out / "report.md").mkdir()  # a directory where the run has a file: the move fails, nothing is lost
    monkeypatch.setattr(paper, "_run_into", lambda out_, backend, duration, log: _write_some(out_))
    with pytest.raises(ConfigError, match=r"out: .*report\.md' is a directory where this run writes a file; nothing"):
        paper.run_paper(out)
    assert (out / "c" / "main.c").read_text() == "from an older run"  # all or nothing
    assert (out / "c" / "mine.c").is_file() and (out / "notes.txt").is_file() and (out / "report.md").is_dir()
    assert sorted(p.name for p in out.iterdir()) == ["c", "notes.txt", "report.md"]
    (out / "report.md").rmdir()
    run = paper.run_paper(out)
    assert run.out == out and run.files == [out / "report.md"] and run.n_files == 2
    assert (out / "report.md").read_text() == "new report\n"
    assert (out / "c" / "main.c").read_text().startswith("int main")   # replaced file by file
    assert (out / "c" / "mine.c").read_text() == "the user's, in c/"    # nothing of the user's removed
    assert (out / "notes.txt").read_text() == "the user's"
    assert sorted(p.name for p in out.iterdir()) == ["c", "notes.txt", "report.md"]
    fresh = tmp_path / "x" / "y"
    run = paper.run_paper(fresh)
    assert sorted(p.name for p in fresh.iterdir()) == ["c", "report.md"] and run.files == [fresh / "report.md"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "x"]


def test_cli_paper_failure_names_out_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    def half_then_fail(out, backend, duration, log):
        _write_some(out)
        raise OSError(errno.ENOSPC, "No space left on device", str(out / "report.md"))
    monkeypatch.setattr(paper, "_run_into", half_then_fail)
    out = tmp_path / "paper_out"
    assert cli.main(["paper", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"fnnsmc-cg paper: error: --out: cannot write {str(out)!r}: No space left on device"]
    assert list(tmp_path.iterdir()) == []


def test_check_json_write_failure_names_json_and_prints_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(checks, "run_checks", lambda robot, samples: [])

    def full_disk(results, path):
        raise OSError(errno.ENOSPC, "No space left on device")  # as write() raises it: no file name
    monkeypatch.setattr(checks, "write_json", full_disk)
    target = tmp_path / "r.json"
    assert cli.main(["check", "--json", str(target)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.strip() == f"fnnsmc-cg check: error: --json: cannot write {str(target)!r}: No space left on device"
