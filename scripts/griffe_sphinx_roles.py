"""A griffe extension: Sphinx roles in abslab's docstrings rendered as code in the API pages.

abslab's docstrings cross-reference with Sphinx roles (``:func:`simulate```,
``:class:`~abslab.core.result.Result```), which read well in ``help()`` and IDEs but which
mkdocstrings (Markdown) would print as they are.  Loaded by mkdocstrings-python
(``extensions:`` in mkdocs.yml), this rewrites each role as inline code before rendering:
``:func:`abslab.x.f``` → ```abslab.x.f```, the ``~`` form → the last component, as Sphinx
shows it.  Plain code, not links: many targets are private or outside the API pages, and an
unresolved link fails ``mkdocs build --strict``.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

#: ``:role:`target``` with any Sphinx domain role, optionally ``~``-shortened.
ROLE = re.compile(r":(?:py:)?(?:func|class|mod|meth|data|attr|exc|obj|const|term|ref)"
                  r":`(~?)([^`]+)`")


def plain(text: str) -> str:
    """``text`` with every Sphinx role as inline code (module docs)."""
    def sub(m: re.Match[str]) -> str:
        target = m.group(2).strip()
        if "<" in target and target.endswith(">"):  # :ref:`title <target>`
            target = target.split("<", 1)[0].strip()
        return f"`{target.rsplit('.', 1)[-1] if m.group(1) else target}`"
    return ROLE.sub(sub, text)


class SphinxRoles(griffe.Extension):  # type: ignore[misc]
    """Rewrite the roles of every docstring griffe loads."""

    def on_instance(self, *, obj: Any, **kwargs: Any) -> None:  # noqa: D102
        if obj.docstring is not None:
            obj.docstring.value = plain(obj.docstring.value)
