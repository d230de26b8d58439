"""Screenshot of an HTML report in headless Chromium, for the README.

    python scripts/report_screenshot.py REPORT.html OUT.png [--chromium /usr/bin/chromium]

Needs Playwright (``pip install playwright``) and a Chromium (Debian: ``apt-get install
chromium``).  Scrolls to the first section: the claims' verdicts, the metrics and the first figure.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from playwright.sync_api import sync_playwright


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("report", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--chromium", default=shutil.which("chromium") or "chromium")
    args = ap.parse_args()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=args.chromium, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 1250})
        page.goto(args.report.resolve().as_uri())
        page.wait_for_function("() => [...document.querySelectorAll('.js-plotly-plot')]"
                               ".every(d => d._fullLayout)", timeout=60_000)
        page.evaluate("() => window.scrollTo(0, document.querySelector('h2').offsetTop - 8)")
        page.wait_for_timeout(500)
        page.screenshot(path=str(args.out))
        browser.close()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
