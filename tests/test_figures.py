"""The docs' images that scripts write are what the scripts write today."""

import subprocess
import sys
from pathlib import Path

import pytest

from figures import check_image

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow  # the boundary-layer sweep: 16 runs
def test_the_smooth_tradeoff_image_is_what_its_script_writes(tmp_path):
    out = tmp_path / "smooth_tradeoff.png"
    subprocess.run([sys.executable, str(ROOT / "scripts" / "smooth_tradeoff.py"), "--out",
                    str(out)], check=True, capture_output=True, timeout=600)
    check_image(ROOT / "docs" / "img" / "smooth_tradeoff.png", out)
