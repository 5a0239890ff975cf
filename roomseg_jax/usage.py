"""The one form of a refused input: ``UsageError``, one line ``<option> <value>: <what was expected>``
(standard library only: every layer that checks user input raises it, the command line prints it)."""

from __future__ import annotations

import re
from typing import NoReturn

MAX_LINE = 1000                      # characters of one error line


class UsageError(ValueError):
    """A user input that cannot work: one line ``<option> <value>: <what was expected>``."""


def fail(option: str, value, expected: str) -> NoReturn:
    raise UsageError(f"{option} {value}: {expected}")


def one_line(text, limit: int = MAX_LINE) -> str:
    """``text`` with its line breaks folded, so a message is always one line, and cut in the middle
    to at most ``limit`` characters (a value quoted in a message may be megabytes long)."""
    text = re.sub(r"\s*\n\s*", " ", str(text)).strip()
    if len(text) > limit:
        half = (limit - 5) // 2
        text = f"{text[:half]} ... {text[-half:]}"
    return text


__all__ = ["MAX_LINE", "UsageError", "fail", "one_line"]
