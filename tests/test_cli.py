"""The CLI shell: output paths are checked before any work, and every failure is one line + exit 2."""
import pytest

from fnnsmc_cg import cli


@pytest.fixture
def a_file(tmp_path):
    f = tmp_path / "plain_file"
    f.write_text("x")
    return f


@pytest.mark.parametrize("argv, match", [
    (["simulate", "--controller", "pid", "--scenario", "nominal", "--json", "{f}/x.json"],
     "--json: expected a file in an existing directory, but .* is not a directory"),
    (["simulate", "--controller", "pid", "--scenario", "nominal", "--csv", "{tmp}/missing/x.csv"],
     "--csv: expected a file in an existing directory, but .* does not exist"),
    (["simulate", "--controller", "pid", "--scenario", "nominal", "--plot", "{tmp}"],
     "--plot: expected a file path, got the directory"),
    (["linearize", "--json", "{f}/x.json"], "--json: expected a file in an existing directory"),
    (["linearize", "--plot-dir", "{f}"], "--plot-dir: expected a directory, got the file"),
    (["codegen", "--out", "{f}"], "--out: expected a directory, got the file"),
    (["codegen", "--preset", "pid", "--out", ""], "--out: expected a non-empty (path|value)"),
    (["paper", "--out", "{f}/sub"], "--out: cannot create the directory .* is not a directory"),
    (["check", "--json", "{tmp}"], "--json: expected a file path, got the directory"),
])
def test_output_paths_checked_first(argv, match, a_file, tmp_path, capsys):
    argv = [a.format(f=a_file, tmp=tmp_path) for a in argv]
    assert cli.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""  # nothing ran
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fnnsmc-cg {argv[0]}: error: ")
    assert __import__("re").search(match, lines[0]), lines[0]


def test_argparse_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["simulate", "--controller", "pid", "--scenario"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--scenario" in err[0]


def test_valid_output_paths_pass(tmp_path):
    assert cli.check_output_path("json", tmp_path / "x.json", "file") == tmp_path / "x.json"
    assert cli.check_output_path("out", tmp_path / "a" / "b", "dir") == tmp_path / "a" / "b"


def test_a_missing_optional_extra_is_one_line(monkeypatch, capsys, tmp_path):
    import builtins

    real_import = builtins.__import__

    def no_yourdfpy(name, *args, **kw):
        if name == "yourdfpy":
            raise ModuleNotFoundError("No module named 'yourdfpy'")
        return real_import(name, *args, **kw)

    urdf = tmp_path / "arm.urdf"
    urdf.write_text("<robot name='a'/>")
    monkeypatch.setattr(builtins, "__import__", no_yourdfpy)
    assert cli.main(["check", "--robot", str(urdf)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "yourdfpy" in err[0] and "pip install 'yourdfpy>=0.0.56'" in err[0], err


def test_version(capsys):
    from fnnsmc_cg import __version__
    with pytest.raises(SystemExit) as ex:
        cli.main(["--version"])
    assert ex.value.code == 0
    assert capsys.readouterr().out == f"fnnsmc-cg {__version__}\n"


def test_help_has_no_markup(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    assert "``" not in capsys.readouterr().out
