"""``abslab`` on the command line: the console script's entry, and ``python -m abslab``.

The command line is imported inside the ``try``: a Ctrl-C in the two seconds its libraries
take to load is one line and exit code 130, like a Ctrl-C later, not an import's traceback.
"""

import sys
from collections.abc import Sequence

from abslab._interrupts import came_of_an_interrupt, lost_interrupts, say_interrupted


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``abslab`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code."""
    with lost_interrupts() as lost:
        try:
            from abslab.cli import main as run

            if lost:  # dropped by an import lock's callback
                raise KeyboardInterrupt
        except BaseException as exc:
            if not came_of_an_interrupt(exc):
                raise
            return say_interrupted()
    return run(argv)


if __name__ == "__main__":
    sys.exit(main())
