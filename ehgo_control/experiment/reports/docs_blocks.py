"""Generated blocks of the docs: the text between a begin and an end marker, rewritten whole."""

from __future__ import annotations

from pathlib import Path


def replace_block(page: Path, begin: str, end: str, content: str) -> None:
    """Rewrite what stands between `begin` and `end` in `page`; refuse, naming them, if either is missing."""
    text = page.read_text()
    if begin not in text or end not in text:
        raise ValueError(f"{page}: the markers {begin} and {end} are missing")
    head, rest = text.split(begin, 1)
    _old, tail = rest.split(end, 1)
    page.write_text(f"{head}{begin}\n{content}\n{end}{tail}")
