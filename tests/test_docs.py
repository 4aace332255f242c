"""The documentation: the README stays a page, every relative link of README.md and docs/ resolves,
every CLI option has help text and every sub-command a description and examples that parse, the
docstring examples run, and (when Sphinx is installed: the ``docs`` extra) the site builds with
``-W``.

The option-help test covers every option of every command as the parsers declare them, so an
option added later without ``help=`` fails here.
"""
from __future__ import annotations

import argparse
import ast
import doctest
import importlib
import json
import os
import pathlib
import re
import shlex
import subprocess
import sys
import textwrap
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
MAX_README_LINES = 250
#: Pages the docs build writes itself (``docs/_ext``), not in the repository: links to them are fine.
GENERATED = {DOCS / "cli.rst", DOCS / "api" / "index.rst", DOCS / "bench-latest.md", DOCS / "gallery.md"}
#: The quick start's two commands; CI (``.ci/run``) runs the second one's test command.
QUICK_START = (
    "python3 -m venv .venv && . .venv/bin/activate && pip install . && fnnsmc-cg paper",
    'python3 -m venv .venv && . .venv/bin/activate && pip install ".[test]" && python -m pytest -q',
)

_LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")


def _slug(heading: str) -> str:
    """MyST's (and GitHub's) anchor of a heading: lower case, punctuation dropped, spaces as ``-``."""
    text = re.sub(r"`([^`]*)`", r"\1", heading.strip()).lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(path: pathlib.Path) -> set:
    anchors, fence = set(), False
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.lstrip().startswith("```"):
            fence = not fence
        m = None if fence else re.match(r"^#{1,6} (.*)$", line)
        if m:
            anchors.add(_slug(m.group(1)))
    return anchors


def broken_links(path: pathlib.Path) -> list:
    """The relative links of a Markdown file whose target file (or ``#anchor`` in it) does not exist."""
    bad, fence = [], False
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.lstrip().startswith("```"):
            fence = not fence
            continue
        if fence:
            continue
        for target in _LINK.findall(line):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
                continue
            file_part, _, anchor = target.partition("#")
            dest = (path.parent / file_part).resolve() if file_part else path
            if not (dest.exists() or dest in GENERATED):
                bad.append(target)
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                bad.append(target)
    return bad


def _markdown_files() -> list:
    return [README, *sorted(DOCS.rglob("*.md"))]


def test_readme_fits_on_a_page():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines (at most {MAX_README_LINES})"


def test_readme_keeps_the_quick_start_commands():
    text = README.read_text(encoding="utf-8")
    for command in QUICK_START:
        assert command in text
    assert "python -m pytest -q" in (ROOT / ".ci" / "run").read_text(encoding="utf-8")


@pytest.mark.parametrize("path", _markdown_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(path):
    assert broken_links(path) == []


def test_link_check_can_fail(tmp_path):
    (tmp_path / "b.md").write_text("# A heading\n\ntext\n", encoding="utf-8")
    page = tmp_path / "a.md"
    page.write_text("[ok](b.md) [ok](b.md#a-heading) [web](https://example.org/x)\n"
                    "```\n[in a fence](nowhere.md)\n```\n"
                    "[missing](nowhere.md) [bad anchor](b.md#no-such-heading)\n", encoding="utf-8")
    assert broken_links(page) == ["nowhere.md", "b.md#no-such-heading"]


# ---- the CLI's help ---------------------------------------------------------------------------

def _subparsers(parser) -> dict:
    for action in parser._actions:  # argparse has no public accessor for its actions
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def help_gaps(parser) -> list:
    """``["<command> <option>: ..."]`` for every option without help text and every sub-command
    without a description or without two or three examples."""
    gaps = []
    for name, sub in _subparsers(parser).items():
        for action in sub._actions:
            if not action.option_strings or isinstance(action, argparse._HelpAction):
                continue
            if action.help == argparse.SUPPRESS and getattr(action, "use", None):
                continue  # a deprecated spelling, hidden (cli.Append(use=...) or cli.Deprecated)
            if not (action.help and action.help.strip()) or action.help == argparse.SUPPRESS:
                gaps.append(f"{name} {action.option_strings[0]}: no help text")
        if not (sub.description and sub.description.strip()):
            gaps.append(f"{name}: no description")
        n = len(examples(sub))
        if not 2 <= n <= 3:
            gaps.append(f"{name}: {n} examples in the epilog (expected 2 or 3)")
    return gaps


def examples(sub) -> list:
    """The example command lines of a sub-command's epilog (``examples:`` then one a line)."""
    epilog = sub.epilog or ""
    if not epilog.startswith("examples:"):
        return []
    return [line.strip() for line in epilog.splitlines()[1:] if line.strip()]


def test_every_option_has_help_and_every_command_examples():
    # LEAD: this covers options other branches add too; an option without help= fails here.
    from fnnsmc_cg.cli import build_parser

    assert help_gaps(build_parser()) == []


def test_help_gaps_can_fail():
    p = argparse.ArgumentParser(prog="x")
    sub = p.add_subparsers(dest="command").add_parser("run", description="does it",
                                                      epilog="examples:\n  x run --a 1\n")
    sub.add_argument("--a", help="an option")
    sub.add_argument("--b")
    assert help_gaps(p) == ["run --b: no help text", "run: 1 examples in the epilog (expected 2 or 3)"]


def test_help_examples_parse():
    from fnnsmc_cg.cli import build_parser

    parser = build_parser()
    seen = 0
    for name, sub in _subparsers(parser).items():
        for line in examples(sub):
            command = line.split("#", 1)[0].split("&&", 1)[0]
            words = shlex.split(command)
            assert words[:2] == ["fnnsmc-cg", name], line
            parser.parse_args(words[1:])  # exits 2 (SystemExit) on a bad example
            seen += 1
    assert seen >= 14


def test_subcommand_help_prints_description_and_examples(capsys):
    from fnnsmc_cg.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "examples:\n  fnnsmc-cg simulate --controller fnnsmc" in out
    assert "zero-order" in out and "``" not in out


_MARKUP = re.compile(r"``|:(func|class|meth|mod|data|attr|ref|doc):`|\*\*")


def help_markup(parser) -> list:
    """``["<command>: <line>"]`` for every line of the top-level help and each sub-command's help that
    shows reStructuredText markup (double backquotes, roles, bold) instead of plain text."""
    found = [f"fnnsmc-cg: {line.strip()}" for line in parser.format_help().splitlines() if _MARKUP.search(line)]
    for name, sub in _subparsers(parser).items():
        found += [f"{name}: {line.strip()}" for line in sub.format_help().splitlines() if _MARKUP.search(line)]
    return found


def test_help_shows_no_markup():
    from fnnsmc_cg.cli import build_parser

    assert help_markup(build_parser()) == []


def test_help_markup_check_can_fail():
    p = argparse.ArgumentParser(prog="x", description="plain")
    sub = p.add_subparsers(dest="command").add_parser("run", description="see :func:`f` and ``x``")
    sub.add_argument("--a", help="plain help")
    assert help_markup(p) == ["run: see :func:`f` and ``x``"]


# ---- the version, written once ---------------------------------------------------------------

def version_mismatches(version: str, citation: str, changelog: str) -> list:
    """Where CITATION.cff or CHANGELOG.md disagree with the package's one version source."""
    bad = []
    m = re.search(r"^version:\s*\"?([^\"\s]+)\"?\s*$", citation, re.M)
    if not m or m.group(1) != version:
        bad.append(f"CITATION.cff: version {m.group(1) if m else None!r}, the package {version!r}")
    if not re.search(rf"^## {re.escape(version)}\b", changelog, re.M):
        bad.append(f"CHANGELOG.md: no section ## {version}")
    return bad


def test_citation_and_changelog_name_the_package_version():
    from symbolic.version import __version__

    assert version_mismatches(__version__, (ROOT / "CITATION.cff").read_text(encoding="utf-8"),
                              (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")) == []


def test_version_check_can_fail():
    assert version_mismatches("0.2.0", "cff-version: 1.2.0\nversion: 0.1.0\n", "## 0.1.0\n") == [
        "CITATION.cff: version '0.1.0', the package '0.2.0'", "CHANGELOG.md: no section ## 0.2.0"]
    assert version_mismatches("0.1.0", 'version: "0.1.0"\n', "# Changelog\n\n## 0.1.0\n- first\n") == []


# ---- docstring examples -----------------------------------------------------------------------

def _modules_with_examples() -> list:
    names = []
    for pkg in ("symbolic", "codegen", "fnnsmc_cg"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if ">>> " in path.read_text(encoding="utf-8"):
                names.append(".".join(path.relative_to(ROOT).with_suffix("").parts))
    return names


def run_doctests(module) -> doctest.TestResults:
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in doctest.DocTestFinder().find(module):
        runner.run(test, out=lambda s: None)
    return runner.summarize(verbose=False)


@pytest.mark.slow
@pytest.mark.parametrize("name", _modules_with_examples())
def test_docstring_examples_run(name):
    result = run_doctests(importlib.import_module(name))
    assert result.attempted > 0 and result.failed == 0, result


def test_doctest_runner_can_fail(tmp_path, monkeypatch):
    (tmp_path / "bad_example_mod.py").write_text(textwrap.dedent('''
        def f():
            """
            >>> 1 + 1
            3
            """
    '''), encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert run_doctests(importlib.import_module("bad_example_mod")).failed == 1


def _ext(name: str):
    """A module of ``docs/_ext`` (the docs build's own extensions), imported by name."""
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(DOCS / "_ext"))


def test_benchmark_page_is_generated_from_the_bench_json(tmp_path):
    benchpage = _ext("benchpage")
    doc = json.loads((DOCS / "_data" / "bench.json").read_text(encoding="utf-8"))
    page = benchpage.render(str(DOCS / "_data" / "bench.json"), str(ROOT))
    assert "`docs/_data/bench.json`" in page and f"machine: {doc['machine']['cpu']}" in page
    median = doc["step"]["c"]["gcc"]["api"]["median"]
    assert f"| C API step (checks), gcc -O2 [ns] | {median:.3g} [" in page
    assert "No benchmark file" in benchpage.render(str(tmp_path / "none.json"), str(ROOT))


# ---- the gallery: the paper's figures, drawn by the docs build ------------------------------------

_ENTRY = {"file": "fig_nominal.png", "scenario": "nominal", "controllers": ["PID", "AF", "FNN-SMC"],
          "duration": 10.0, "samples": 10000}


def test_gallery_captions_name_the_command_and_the_settings():
    gallery = _ext("gallery")
    internals = {**_ENTRY, "file": "fig_fnnsmc_internals.png", "scenario": None, "controllers": ["FNN-SMC"]}
    page = gallery.render([_ENTRY, internals], None, "c", 2.5, cached=False)
    assert page.count("```{figure} _gallery/") == 2
    assert "Made by `fnnsmc-cg paper` (10 s per run, 10000 samples, backend `c`): `fig_nominal.png`" in page
    assert "shorter than the paper's" not in page and "Making them took 2.5 s." in page
    short = gallery.render([{**_ENTRY, "duration": 4.0, "samples": 4000}], 4.0, "vm", 1.0, cached=True)
    assert "`fnnsmc-cg paper --backend vm --duration 4`" in short and "shorter than the paper's" in short
    assert "(4 s per run, 4000 samples, backend `vm`)" in short and "reused" in short


def test_gallery_cache_key_follows_the_sources(tmp_path):
    gallery = _ext("gallery")
    (tmp_path / "symbolic").mkdir()
    src = tmp_path / "symbolic" / "m.py"
    src.write_text("X = 1\n", encoding="utf-8")
    key = gallery.source_key(str(tmp_path), None)
    assert gallery.source_key(str(tmp_path), None) == key
    assert gallery.source_key(str(tmp_path), 4.0) != key        # the settings
    src.write_text("X = 2\n", encoding="utf-8")                 # a source
    assert gallery.source_key(str(tmp_path), None) != key


def test_gallery_duration_is_checked_as_the_papers(monkeypatch):
    from symbolic.errors import ConfigError

    gallery = _ext("gallery")
    monkeypatch.delenv(gallery.DURATION_ENV, raising=False)
    assert gallery.duration_from_env() is None
    monkeypatch.setenv(gallery.DURATION_ENV, "5")
    assert gallery.duration_from_env() == 5.0
    for bad in ("2", "x"):  # before the disturbance of Sec. IV.B starts; not a number
        monkeypatch.setenv(gallery.DURATION_ENV, bad)
        with pytest.raises(ConfigError, match=gallery.DURATION_ENV):
            gallery.duration_from_env()


@pytest.mark.slow
def test_gallery_figures_are_the_paper_runs(tmp_path):
    gallery = _ext("gallery")
    entries = gallery.figures(str(tmp_path), duration=3.5)
    assert [e["file"] for e in entries] == ["fig_nominal.png", "fig_payload.png", "fig_disturbance.png",
                                            "fig_fnnsmc_internals.png"]
    assert all(e["samples"] == 3500 and e["duration"] == pytest.approx(3.5) for e in entries)
    for e in entries:
        assert (tmp_path / e["file"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _python_blocks(path: pathlib.Path) -> list:
    return re.findall(r"```python\n(.*?)```", path.read_text(encoding="utf-8"), re.S)


@pytest.mark.slow
def test_readme_python_example_runs_as_shown():
    blocks = {b for p in (README, DOCS / "getting-started.md") for b in _python_blocks(p)}
    assert len(blocks) == 1  # the README's example, copied unchanged into Getting started
    proc = subprocess.run([sys.executable, "-c", blocks.pop()], capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, check=True)
    rms_line, failing_line = proc.stdout.strip().splitlines()[-2:]
    rms = [float(v) for v in rms_line.strip("()[]").split(",")]
    assert len(rms) == 6 and all(0.0 < v < 0.1 for v in rms)  # per joint of the UR5 [rad]
    failing = ast.literal_eval(failing_line)  # a list of check names, printed by the example
    assert "printed_vs_derived:G[0]" in failing and "lyapunov_printed_robust_term" in failing  # rows 1, 12
    assert "lyapunov_corrected_robust_term" not in failing


# ---- numpydoc validation ([tool.numpydoc_validation] in pyproject.toml) -------------------------




def numpydoc_findings(paths, config_dir=ROOT) -> list:
    """``["file:line: CODE name: message"]`` for the checks and exclusions of ``config_dir``'s
    ``pyproject.toml`` (what ``numpydoc lint FILE.py`` reports)."""
    import warnings

    from numpydoc.hooks import validate_docstrings

    config = validate_docstrings.parse_config(config_dir)
    found = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # numpydoc's "Unknown section" notes on free-form sections
        for path in paths:
            for where, name, code, message in validate_docstrings.process_file(str(path), config):
                found.append(f"{os.path.relpath(where, ROOT)}: {code} {name}: {message}")
    return found


def _package_files() -> list:
    files = []
    for pkg in ("symbolic", "codegen", "fnnsmc_cg"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            files.append(path)
    return files


@pytest.mark.slow
def test_numpydoc_validation_finds_no_gaps():
    pytest.importorskip("numpydoc", reason="the docs extra is not installed (pip install '.[docs]')")
    files = _package_files()
    assert len(files) > 60
    assert numpydoc_findings(files) == []


def test_numpydoc_validation_can_fail(tmp_path):
    pytest.importorskip("numpydoc", reason="the docs extra is not installed (pip install '.[docs]')")
    mod = tmp_path / "undocumented_mod.py"
    mod.write_text(textwrap.dedent('''
        def scale(x, gain, extra):
            """Scale ``x``.

            Parameters
            ----------
            x : float
                The value [m].
            gain : float
            unknown : int
                Not a parameter.

            Returns
            -------
            float
            """
            return gain * x


        def _private(y):
            """Not public: not checked."""


        class Arm:
            """An arm."""

            def step(self, dt):
                """One step."""

            def _helper(self, z):
                """Not public."""
    '''), encoding="utf-8")
    found = [f.split(": ", 1)[1] for f in numpydoc_findings([mod])]
    assert sorted(found) == sorted([
        "PR01 undocumented_mod.scale: Parameters {'extra'} not documented",
        "PR02 undocumented_mod.scale: Unknown parameters {'unknown'}",
        "PR07 undocumented_mod.scale: Parameter \"gain\" has no description",
        "RT03 undocumented_mod.scale: Return value has no description",
        "PR01 undocumented_mod.Arm.step: Parameters {'dt'} not documented",
    ])


# ---- the Sphinx build -------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("FNNSMC_DOCS_BUILD"),
                    reason="the Sphinx build (about 35 s) runs as its own step of .ci/run; FNNSMC_DOCS_BUILD=1 runs it here")
def test_docs_build_without_warnings(tmp_path):
    pytest.importorskip("sphinx", reason="the docs extra is not installed (pip install '.[docs]')")
    pytest.importorskip("numpydoc", reason="the docs extra is not installed (pip install '.[docs]')")
    pytest.importorskip("myst_parser", reason="the docs extra is not installed (pip install '.[docs]')")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                           "-d", str(tmp_path / "doctrees"), str(DOCS), str(tmp_path / "html")],
                          capture_output=True, text=True, cwd=ROOT)
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert (tmp_path / "html" / "cli.html").exists() and (tmp_path / "html" / "api.html").exists()
    gallery = (tmp_path / "html" / "gallery.html").read_text(encoding="utf-8")
    assert gallery.count('src="_images/fig_') == 4 and "Made by <code" in gallery
    print(f"docs build: {elapsed:.1f} s")


def test_readme_attribution_figures_come_from_the_generated_page():
    """The README's figures on which term carries the robustness are the ones ``python -m
    bench.attribution`` wrote into docs/attribution.md (a changed page or a retyped README fails)."""
    import re

    line = next(l for l in README.read_text(encoding="utf-8").splitlines() if "attribution.md" in l)
    page = (DOCS / "attribution.md").read_text(encoding="utf-8")
    figures = re.findall(r"\+\d+ to \+\d+ %", line)
    assert len(figures) == 2, line
    for f in figures:
        assert f in page, f"README figure {f!r} is not on docs/attribution.md"
    assert "+1 to +2 %" not in page  # the mutation below must not be on the page
    mutated = line.replace(figures[0], "+1 to +2 %")
    assert not all(f in page for f in re.findall(r"\+\d+ to \+\d+ %", mutated))
