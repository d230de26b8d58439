"""MkDocs hooks of the documentation site (``hooks:`` in mkdocs.yml).

``mkdocs build`` (``--strict`` included) and ``mkdocs serve`` work on a fresh clone by
themselves: before the build, the example gallery (``docs/gallery/``, generated, not in git)
is executed from ``examples/notebooks/`` when a page is missing or older than its notebook
(``scripts/build_gallery.py``; a minute or two).  ``ABSLAB_DOCS_NO_GALLERY=1`` skips it, and
the build then fails on the missing pages with a message saying how to make them.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import sys
from pathlib import Path
from typing import Any

log = logging.getLogger("mkdocs.plugins.abslab")
HERE = Path(__file__).resolve().parent


def _gallery() -> Any:
    spec = importlib.util.spec_from_file_location("abslab_build_gallery",
                                                  HERE / "build_gallery.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def on_pre_build(config: Any, **_: Any) -> None:
    """Execute the gallery's notebooks if their pages are missing or stale."""
    gallery = _gallery()
    out = Path(config["docs_dir"]) / "gallery"
    todo = gallery.stale(out)
    if not todo:
        return
    names = ", ".join(p.name for p in todo)
    if os.environ.get("ABSLAB_DOCS_NO_GALLERY") == "1":
        log.warning(f"the example gallery is missing or stale ({names}): run "
                    "'python scripts/build_gallery.py' first (ABSLAB_DOCS_NO_GALLERY=1 "
                    "skipped it)")
        return
    log.info(f"building the example gallery: executing {names} (a minute or two; "
             "'python scripts/build_gallery.py' does it beforehand)")
    try:
        gallery.build(out, say=log.info)
    except ModuleNotFoundError as exc:
        raise SystemExit(f"the example gallery needs {exc.name}: pip install -e '.[docs]' "
                         "(or run mkdocs with ABSLAB_DOCS_NO_GALLERY=1)") from None
