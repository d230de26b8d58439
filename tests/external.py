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


def missing(what: str) -> None:
    """Skip (or, in CI, fail) a test whose independent tool is not there."""
    if REQUIRED:
        pytest.fail(f"{what} is required (ABSLAB_REQUIRE_EXTERNAL=1) but not available")
    pytest.skip(f"{what} not available", allow_module_level=True)


def module(name: str) -> Any:
    """Import an optional module (an extra, an independent implementation), or skip/fail.

    The one guard for optional imports: use it instead of ``pytest.importorskip``, which
    would skip even where ``ABSLAB_REQUIRE_EXTERNAL=1`` asks for every independent check.
    """
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        missing(f"the Python module {name!r} ({exc})")
        raise  # pragma: no cover - missing() always raises


def executable(name: str) -> str:
    """The path of a command-line tool (e.g. the Debian ``fuzzylite``)."""
    path = shutil.which(name)
    if path is None:
        missing(f"the {name!r} command")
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
