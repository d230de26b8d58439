"""Which code a run ran: a fingerprint of abslab's own sources, and the git state.

numba stamps a cached compilation with the source file of the function compiled, but the
core inlines functions across modules, so an edit to ``friction.py`` would leave the cached
loop of ``core/loop.py`` running the old friction curve.  Resume keys had the same gap: the
version string does not change when the numerics do.  Everything that can go stale is
therefore keyed by :data:`SOURCE_FINGERPRINT`, a hash over every ``.py`` file of the
installed package, computed once at import (about a millisecond):

- the compile cache lives in a folder named by it (:func:`compile_cache_dir`), unless
  ``NUMBA_CACHE_DIR`` is set, so an edit anywhere recompiles everything that might inline it;
- batch, compare, study and tune row keys include it (:func:`~abslab.workflows.batch.scenario_key`),
  so a resumed job recomputes rows that older code produced;
- every manifest records it with the git commit and whether the tree had local changes
  (:func:`provenance`).

This module sits at the bottom of the package: it imports only the version.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import time
from functools import cache
from pathlib import Path

from abslab._version import __version__

#: The package's source folder (this module is ``abslab/core/provenance.py``).
PACKAGE_DIR = Path(__file__).resolve().parents[1]
#: Compile-cache folders of other fingerprints unused for this long are removed [s].
STALE_CACHE_AGE = 14 * 24 * 3600.0


def _source_fingerprint(root: Path) -> str:
    """sha256 over the relative path and bytes of every ``.py`` file under ``root`` (16 hex)."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root).as_posix()
        if "__pycache__" in rel:
            continue
        h.update(rel.encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


#: The fingerprint of the sources this process imported abslab from.
SOURCE_FINGERPRINT = _source_fingerprint(PACKAGE_DIR)


def cache_root() -> Path:
    """Where abslab keeps its compile caches: ``$ABSLAB_CACHE_DIR``, else the user cache.

    The user cache is ``$XDG_CACHE_HOME/abslab`` (``~/.cache/abslab`` by default).
    """
    env = os.environ.get("ABSLAB_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "abslab"


def _writable(d: Path) -> bool:
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(d, os.W_OK)


def compile_cache_dir() -> Path | None:
    """The compile-cache folder of this code, or None where ``NUMBA_CACHE_DIR`` decides.

    ``<cache_root>/numba/<fingerprint>``; if that cannot be created, a folder under the
    system's temporary directory.  Folders of other fingerprints not used for
    :data:`STALE_CACHE_AGE` are removed on the way.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    for parent in (cache_root() / "numba",
                   Path(tempfile.gettempdir()) / f"abslab-{os.getuid()}" / "numba"):
        d = parent / SOURCE_FINGERPRINT
        if _writable(d):
            _prune(parent)
            os.utime(d)
            return d
    return None


def _prune(parent: Path) -> None:
    now = time.time()
    try:
        entries = list(parent.iterdir())
    except OSError:
        return
    for e in entries:
        try:
            old = e.name != SOURCE_FINGERPRINT and now - e.stat().st_mtime > STALE_CACHE_AGE
        except OSError:
            continue
        if old and e.is_dir():
            shutil.rmtree(e, ignore_errors=True)


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(PACKAGE_DIR), *args], capture_output=True,
                             text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


@cache
def git_state() -> tuple[str | None, bool | None]:
    """The commit of the checkout abslab runs from and whether it has local changes.

    ``(None, None)`` when abslab is not imported from a git checkout (an installed wheel).
    The dirty flag covers tracked and untracked files of the checkout (``git status``).
    """
    head = _git("rev-parse", "HEAD")
    if head is None:
        return None, None
    status = _git("status", "--porcelain", "--untracked-files=normal")
    return head.strip() or None, (bool(status.strip()) if status is not None else None)


def provenance() -> dict[str, object]:
    """What identifies the code of a run: version, source fingerprint, git commit, dirty."""
    commit, dirty = git_state()
    return {"abslab_version": __version__, "source_fingerprint": SOURCE_FINGERPRINT,
            "git_commit": commit, "git_dirty": dirty}
