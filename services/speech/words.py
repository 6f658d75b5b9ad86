"""Words of a transcript as the strategies and the orchestrator compare them: lower case,
punctuation dropped, plural endings removed. Pure."""

from __future__ import annotations

import re

_WORD = re.compile(r"[a-z0-9]+")


def singular(token: str) -> str:
    """A cheap English singular: bolts -> bolt, boxes -> box, assemblies -> assembly."""
    if len(token) > 4 and token.endswith("ies"):
        return token[:-3] + "y"
    if len(token) > 3 and token.endswith("es") and token[:-2].endswith(("s", "x", "ch", "sh")):
        return token[:-2]
    if len(token) > 3 and token.endswith("s") and not token.endswith(("ss", "us", "is")):
        return token[:-1]
    return token


def tokens(text: str) -> list[str]:
    return [singular(t) for t in _WORD.findall(text.lower())]
