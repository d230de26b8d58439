"""Execute the example notebooks and write them as pages of the documentation site.

    python scripts/build_gallery.py [--out docs/gallery]

Each ``examples/notebooks/*.py`` (jupytext percent format) is run top to bottom with nbclient
on a fresh Python kernel, in a scratch folder, and written as ``OUT/NAME.md``: its markdown,
its code, the code's printed output and its figures (``OUT/img/NAME_N.png``).  A cell that
raises fails the build.  ``OUT/index.md`` lists them.  ``mkdocs build --strict`` then builds
the site with them; ``.ci/run`` does both.
"""

from __future__ import annotations

import argparse
import base64
import tempfile
import time
from pathlib import Path

import jupytext
import nbclient

ROOT = Path(__file__).resolve().parents[1]


def page(name: str, nb, img_dir: Path) -> str:  # type: ignore[no-untyped-def]
    """The executed notebook as markdown, figures saved beside it."""
    out, n_img = [], 0
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            out.append(cell.source)
            continue
        out.append(f"```python\n{cell.source}\n```")
        for o in cell.get("outputs", []):
            if o.output_type == "stream" and o.get("text", "").strip():
                out.append(f"```text\n{o['text'].rstrip()}\n```")
            elif o.output_type in ("display_data", "execute_result"):
                data = o.get("data", {})
                if "image/png" in data:
                    n_img += 1
                    img = img_dir / f"{name}_{n_img}.png"
                    img.write_bytes(base64.b64decode(data["image/png"]))
                    out.append(f"![figure {n_img}](img/{img.name})")
                elif "text/plain" in data:
                    out.append(f"```text\n{data['text/plain'].rstrip()}\n```")
    return "\n\n".join(out) + "\n"


NOTEBOOKS = ROOT / "examples" / "notebooks"
GALLERY = ROOT / "docs" / "gallery"


def stale(out: Path = GALLERY) -> list[Path]:
    """The notebooks whose page is missing or older than the notebook (or the index)."""
    if not (out / "index.md").is_file():
        return sorted(NOTEBOOKS.glob("*.py"))
    return [src for src in sorted(NOTEBOOKS.glob("*.py"))
            if not (out / f"{src.stem}.md").is_file()
            or (out / f"{src.stem}.md").stat().st_mtime < src.stat().st_mtime]


def build(out: Path = GALLERY, say=print) -> None:  # type: ignore[no-untyped-def]
    """Execute every notebook and write its page, the figures and the index into ``out``."""
    img_dir = out / "img"
    img_dir.mkdir(parents=True, exist_ok=True)
    index = ["# Examples", "",
             "Each example is a notebook in `examples/notebooks/` (jupytext percent format: "
             "open it in Jupyter, or run it as a script), executed when the site is built "
             "(`python scripts/build_gallery.py`, or by `mkdocs build` when a page is "
             "missing or older than its notebook), so its outputs below are real.", ""]
    for src in sorted(NOTEBOOKS.glob("*.py")):
        nb = jupytext.read(src)
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="abslab-gallery-") as work:
            nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                                    resources={"metadata": {"path": work}}).execute()
        title = next((c.source.splitlines()[0].lstrip("# ") for c in nb.cells
                      if c.cell_type == "markdown"), src.stem)
        (out / f"{src.stem}.md").write_text(page(src.stem, nb, img_dir))
        index.append(f"- [{title}]({src.stem}.md) (`examples/notebooks/{src.name}`)")
        say(f"{src.name}: executed in {time.perf_counter() - t0:.1f} s")
    (out / "index.md").write_text("\n".join(index) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=GALLERY)
    args = ap.parse_args()
    build(args.out)


if __name__ == "__main__":
    main()
