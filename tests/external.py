"""Independent implementations and optional modules the tests need, found or set up once.

Each helper returns the tool, or skips the test when it is missing; with
``ABSLAB_REQUIRE_EXTERNAL=1`` (set by ``.ci/run``) a missing tool fails the test instead, so
CI cannot pass by skipping the independent checks.
"""

from __future__ import annotations

import importlib
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

REQUIRED = os.environ.get("ABSLAB_REQUIRE_EXTERNAL") == "1"


#: The system tools the suite uses and the Debian packages that bring them (the README's
#: Quick start gives the one apt-get line; ``.ci/run`` installs them all).
PACKAGES = {
    "cc": "gcc",
    "gcc": "gcc",
    "g++": "g++",
    "clang": "clang",
    "fuzzylite": "fuzzylite",
    "octave": "octave octave-fuzzy-logic-toolkit",
    "chromium": "chromium",
}


def missing(what: str, *, why: str = "not available") -> None:
    """Skip (or, in CI, fail) a test whose independent tool is not there."""
    if REQUIRED:
        pytest.fail(f"{what} is required (ABSLAB_REQUIRE_EXTERNAL=1) but {why}")
    pytest.skip(f"{what} {why}", allow_module_level=True)


def module(name: str) -> Any:
    """Import an optional module (an extra, an independent implementation), or skip/fail.

    The one guard for optional imports: use it instead of ``pytest.importorskip``, which
    would skip even where ``ABSLAB_REQUIRE_EXTERNAL=1`` asks for every independent check.
    """
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        missing(f"the Python module {name!r} ({exc}; pip install -e '.[test]' brings it)")
        raise  # pragma: no cover - missing() always raises


def tool_missing(name: str) -> str:
    """The one line that names a missing command and the package that brings it."""
    package = PACKAGES.get(name)
    return f"the {name!r} command" + (f" (apt-get install {package})" if package else "")


def executable(name: str) -> str:
    """The path of a command-line tool (e.g. the Debian ``fuzzylite``)."""
    path = shutil.which(name)
    if path is None:
        missing(tool_missing(name))
    assert path is not None
    return path


def side_venv(cache: Path, name: str, requirements: list[str]) -> Path:
    """The Python of a virtual environment of its own with ``requirements`` (made once).

    ``ABSLAB_<NAME>_PYTHON`` names an existing one instead.
    """
    env = os.environ.get(f"ABSLAB_{name.upper()}_PYTHON")
    if env:
        return Path(env)
    venv = cache / name
    py = venv / "bin" / "python"
    marker = venv / ".ready"
    if not marker.exists():
        try:
            subprocess.run([sys.executable, "-m", "venv", "--clear", str(venv)], check=True,
                           capture_output=True, timeout=300)
            subprocess.run([str(py), "-m", "pip", "install", "--quiet", *requirements],
                           check=True, capture_output=True, timeout=600)
        except (subprocess.SubprocessError, OSError) as exc:
            missing(f"a virtual environment with {requirements} ({exc})")
        marker.write_text(" ".join(requirements))
    return py
