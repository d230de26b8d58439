"""The API reference: no raw Sphinx roles in what mkdocstrings renders (issue 21)."""

import re
import sys
from pathlib import Path

import pytest

import external

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import griffe_sphinx_roles  # noqa: E402

RAW = re.compile(r":(?:func|class|mod|meth|data|attr|exc|obj):`")


def docstrings(package):
    out = []

    def walk(obj):
        if obj.is_alias:
            return
        if obj.docstring is not None:
            out.append(obj.docstring.value)
        for member in obj.members.values():
            walk(member)
    walk(package)
    return out


@pytest.fixture(scope="module")
def griffe():
    return external.module("griffe")


def test_the_extension_leaves_no_raw_role_in_any_docstring(griffe):
    plain = griffe.load("abslab", search_paths=[str(ROOT / "src")])
    raw = sum(len(RAW.findall(d)) for d in docstrings(plain))
    assert raw > 200  # the source uses them: the check can fail
    ext = griffe.load_extensions(griffe_sphinx_roles.SphinxRoles)
    rendered = griffe.load("abslab", search_paths=[str(ROOT / "src")], extensions=ext)
    left = [d for d in docstrings(rendered) if RAW.search(d)]
    assert not left, left[:3]


def test_roles_become_code_as_sphinx_shows_them():
    text = ("see :func:`abslab.core.loop.simulate`, :class:`~abslab.core.result.Result` and "
            ":ref:`the guide <guide>`; ``:func:`` alone stays")
    assert griffe_sphinx_roles.plain(text) == (
        "see `abslab.core.loop.simulate`, `Result` and `the guide`; ``:func:`` alone stays")


def test_mkdocs_yml_loads_the_extension_and_the_gallery_hook():
    text = (ROOT / "mkdocs.yml").read_text()
    assert "scripts/griffe_sphinx_roles.py:SphinxRoles" in text
    assert "scripts/mkdocs_hooks.py" in text
