"""Process helpers for the tests that kill parents and clusters (Linux: reads /proc)."""

from pathlib import Path


def _stat(pid: int | str) -> list[str]:
    """The fields of /proc/PID/stat after the command name: state, ppid, ..."""
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()


def children_of(pid: int) -> set[int]:
    """The direct children of ``pid``."""
    return descendants_of(pid, depth=1)


def descendants_of(pid: int, depth: int | None = None) -> set[int]:
    """The processes below ``pid`` (``depth`` levels; all without it)."""
    kids: dict[int, set[int]] = {}
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                kids.setdefault(int(_stat(p.name)[1]), set()).add(int(p.name))
            except (OSError, IndexError, ValueError):
                continue
    out: set[int] = set()
    level, todo = 0, [pid]
    while todo and (depth is None or level < depth):
        nxt = [c for parent in todo for c in kids.get(parent, ()) if c not in out]
        out.update(nxt)
        todo, level = nxt, level + 1
    return out


def alive(pid: int) -> bool:
    """Whether ``pid`` is running (not gone, not a zombie)."""
    try:
        return _stat(pid)[0] != "Z"
    except (OSError, IndexError):
        return False
