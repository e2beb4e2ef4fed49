"""A griffe extension for the API reference: the docstrings' Sphinx roles (``:class:`~a.b.C```,
``:func:`x```) shown as code (``C``, ``x``) instead of verbatim role markup. Only the text the site
renders changes; the docstrings stay as they are for help() and editors."""
from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|attr|data|exc|obj):`(~?)([^`]+)`")


def _code(m: re.Match[str]) -> str:
    target = m.group(2)
    return f"`{target.rpartition('.')[2] if m.group(1) else target}`"


class SphinxRolesAsCode(griffe.Extension):
    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = ROLE.sub(_code, obj.docstring.value)
