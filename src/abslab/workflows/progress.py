"""One progress type for every long job: a bar with rate and ETA on stderr (tqdm).

``with progress(total, enabled) as tick: ... tick(n)`` shows ``n`` more units done; disabled,
or with nothing to do, it shows nothing and ``tick`` does nothing.  The batch runner, the
distributed engine (studies, tuning's held-out runs) and ``abslab compare`` all use it, so
every long command looks and behaves alike (``--no-progress`` turns it off).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def progress(total: int, enabled: bool = True, *,
             unit: str = "run") -> Iterator[Callable[[int], None]]:
    """A progress bar over ``total`` units, closed when the block ends (however it ends)."""
    if not enabled or total <= 0:
        yield lambda _n: None
        return
    from tqdm import tqdm

    bar = tqdm(total=total, unit=unit, file=sys.stderr, dynamic_ncols=True, smoothing=0.1)
    try:
        yield lambda n: bar.update(n) and None
    finally:
        bar.close()
