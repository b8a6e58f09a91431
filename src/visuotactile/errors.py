"""Errors raised for bad input.

Every error a user can cause is an :class:`InputError` (a ``ValueError``) whose message says
what was wrong and what was expected; the command line turns it into one line on stderr and
exit status 2.
"""

__all__ = ["InputError", "one_line"]


class InputError(ValueError):
    """Bad input: the message says what was wrong and what was expected."""


def one_line(exc, limit: int = 0) -> str:
    """An exception's (or a text's) message on one line, cut to ``limit`` characters if > 0.

    Parsers and h5py report over several lines (pydantic's over sixteen); a user's error
    message must be one.

    >>> one_line(ValueError("bad\\n  header"))
    'bad header'
    """
    text = " ".join(str(exc).split())
    return text if not limit or len(text) <= limit else text[:limit - 3] + "..."
