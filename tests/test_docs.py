"""Every code block of the README and the docs runs (or says why it cannot).

Rules, per Markdown file, blocks in order, in one scratch folder per file (with ``docs`` and
``examples`` linked in, so paths relative to the repository root work):

- ``python``: executed, the file's blocks sharing one namespace;
- ``sh`` / ``bash``: run by bash with ``-euo pipefail``, this environment's commands first
  on the PATH;
- ``console``: each ``$ command`` line is run and its output must equal the lines below it;
- ``toml``: parsed;
- ``c``: compiled (syntax and types) against the headers the file's earlier blocks wrote;
- ``text``: output shown to the reader, not code;
- a block right after ``<!-- not-run: REASON -->`` is skipped, and the reason must be given;
- a block right after ``<!-- needs: TOOL -->`` runs where the command TOOL is on the PATH;
  where it is not, the page's other blocks still run and the test then skips with one line
  naming the tool and its package (fails with ``ABSLAB_REQUIRE_EXTERNAL=1``).

A fence without a language fails: say what it is.  The gallery pages are generated from
notebooks that ``scripts/build_gallery.py`` executes; the API pages are directives.
"""

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import external
from abslab.core._jit import COMPILE_AGAIN, COMPILE_NOTICE

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted(p for p in (ROOT / "docs").rglob("*.md")
                                     if p.parts[len(ROOT.parts) + 1] not in ("gallery", "api"))]
FENCE = re.compile(r"^(?P<marker><!-- (?P<kind>not-run|needs):(?P<reason>[^>]*)-->\s*\n)?"
                   r"```(?P<lang>[\w-]*)"
                   r"[^\n]*\n(?P<body>.*?)^```\s*$", re.S | re.M)
LANGS = {"python", "sh", "bash", "console", "toml", "c", "text"}


def blocks(path):
    text = path.read_text()
    for m in FENCE.finditer(text):
        needs = m.group("kind") == "needs"
        yield (text[:m.start()].count("\n") + 1 + (1 if m.group("marker") else 0),
               m.group("lang"), m.group("body"), None if needs else m.group("reason"),
               m.group("reason").strip() if needs else None)


def environment():
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["NO_MKDOCS_2_WARNING"] = "1"
    # the documented small flag of long jobs: a study of the docs runs 4 draws here, not its
    # full size (the command is the same; docs/study.md, "A quick look")
    env["ABSLAB_STUDY_DRAWS"] = "4"
    return env


COMPILING = re.compile("|".join([re.escape(COMPILE_NOTICE), re.escape(COMPILE_AGAIN),
                                 r"compiled in \d+\.\d s; cached for the next runs"]))


def run_console(body, where, cwd):
    lines = body.rstrip("\n").splitlines()
    i = 0
    while i < len(lines):
        assert lines[i].startswith("$ "), f"{where}: console blocks start each command with '$ '"
        cmd, expected = lines[i][2:], []
        i += 1
        while i < len(lines) and not lines[i].startswith("$ "):
            expected.append(lines[i])
            i += 1
        res = subprocess.run(["bash", "-c", cmd], cwd=cwd, env=environment(),
                             capture_output=True, text=True, timeout=600)
        # a page shows a warm run: the lines of a cold compile (first run after an edit) go
        got = [ln for ln in (res.stdout + res.stderr).rstrip("\n").splitlines()
               if not COMPILING.fullmatch(ln)]
        assert got == expected, f"{where}: `{cmd}` printed {got!r}"


#: Pages whose blocks launch whole studies, clusters, FMU or C builds, or many runs: slow.
SLOW_PAGES = {"README.md", "docs/export-fmu.md", "docs/export-fuzzy.md", "docs/export-c.md",
              "docs/guide/paper-study.md", "docs/study.md", "docs/index.md"}


@pytest.mark.parametrize("page", [
    pytest.param(p, marks=[pytest.mark.slow] if str(p.relative_to(ROOT)) in SLOW_PAGES else [])
    for p in PAGES], ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_every_code_block_runs(page, tmp_path, monkeypatch):
    for name in ("docs", "examples"):
        (tmp_path / name).symlink_to(ROOT / name)
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "__main__"}
    skipped = []
    for line, lang, body, reason, needs in blocks(page):
        where = f"{page.relative_to(ROOT)}:{line}"
        if reason is not None:
            assert reason.strip(), f"{where}: a not-run block must say why"
            continue
        if needs is not None:
            assert needs in external.PACKAGES, f"{where}: needs {needs!r}: add it to PACKAGES"
            if shutil.which(needs) is None:
                skipped.append(f"{where}: {external.tool_missing(needs)}")
                continue
        assert lang in LANGS, f"{where}: fence language {lang!r}; use one of {sorted(LANGS)}"
        if lang == "python":
            exec(compile(body, where, "exec"), namespace)
        elif lang in ("sh", "bash"):
            res = subprocess.run(["bash", "-euo", "pipefail", "-c", body], cwd=tmp_path,
                                 env=environment(), capture_output=True, text=True,
                                 timeout=900)
            assert res.returncode == 0, f"{where}: exit {res.returncode}\n{res.stderr[-3000:]}"
        elif lang == "console":
            run_console(body, where, tmp_path)
        elif lang == "toml":
            tomllib.loads(body)
        elif lang == "c":
            cc = shutil.which("cc")
            if cc is None:
                skipped.append(f"{where}: {external.tool_missing('cc')}")
                continue
            includes = sorted({f"-I{h.parent}" for h in tmp_path.rglob("*.h")})
            src = tmp_path / f"block_{line}.c"
            src.write_text(body)
            res = subprocess.run([cc, "-std=c99", "-Wall", "-Werror", "-fsyntax-only",
                                  *includes, str(src)], capture_output=True, text=True)
            assert res.returncode == 0, f"{where}: {res.stderr}"
    if skipped:
        external.missing("; ".join(skipped),
                         why="not on the PATH (the page's other blocks ran)")


def test_the_rules_catch_an_unmarked_or_untyped_block(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("a\n\n<!-- not-run:   -->\n```sh\nfalse\n```\n\n```\nuntyped\n```\n"
                    "<!-- needs: fuzzylite -->\n```sh\nfuzzylite\n```\n")
    found = list(blocks(page))
    assert found[0][3].strip() == "" and found[1][1] == ""  # both would fail the test above
    assert found[2][3] is None and found[2][4] == "fuzzylite"  # runs only where the tool is
