"""Write the documentation's figures from the code: ``docs/img/fig3_slip.png`` ... ``fig7``.

The README's and the docs' images are what ``abslab reproduce`` writes, and
``smooth_tradeoff.png`` is what ``scripts/smooth_tradeoff.py`` writes; this script runs both
and copies the results into ``docs/img/``.  ``tests/test_paper.py`` and
``tests/test_figures.py`` fail when the committed images differ from what the code writes.

Usage:  python scripts/update_figures.py [--no-tradeoff]   (~30 s warm)
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"
#: The figures of ``abslab reproduce`` the docs show.
REPRODUCED = ("fig3_slip.png", "fig4_control.png", "fig5_phase.png",
              "fig6_quarter_car_slip.png", "fig7_network.png")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--no-tradeoff", action="store_true",
                    help="skip smooth_tradeoff.png (its sweep takes about 10 s)")
    args = ap.parse_args()
    from abslab.workflows.reproduce import reproduce

    with tempfile.TemporaryDirectory() as tmp:
        reproduce(tmp, progress=None)
        for name in REPRODUCED:
            shutil.copyfile(Path(tmp) / name, IMG / name)
            print(f"wrote {IMG / name}")
    if not args.no_tradeoff:
        subprocess.run([sys.executable, str(ROOT / "scripts" / "smooth_tradeoff.py"), "--out",
                        str(IMG / "smooth_tradeoff.png")], check=True)
        print(f"wrote {IMG / 'smooth_tradeoff.png'}")


if __name__ == "__main__":
    main()
