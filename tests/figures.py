"""Compare a committed documentation image with the one the code writes now."""

from pathlib import Path

import numpy as np
from matplotlib import image

#: Share of pixels that may differ (anti-aliasing of one glyph); a changed label, line or
#: layout moves far more (issue 32: fig4 was an older layout, 9 % of its pixels off).
TOLERANCE = 0.002


def differing_share(committed: Path, written: Path) -> float:
    """The share of pixels that differ by more than one level in any channel (1.0: sizes)."""
    a, b = image.imread(committed), image.imread(written)
    if a.shape != b.shape:
        return 1.0
    return float(np.mean(np.any(np.abs(a - b) > 1.5 / 255, axis=-1)))


def check_image(committed: Path, written: Path) -> None:
    """Fail, naming the script that regenerates it, if ``committed`` is not what is written."""
    share = differing_share(committed, written)
    assert share <= TOLERANCE, (
        f"{committed.name}: {share:.1%} of its pixels differ from what the code writes; "
        "regenerate it with python scripts/update_figures.py")
