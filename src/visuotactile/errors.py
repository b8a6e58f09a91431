"""Errors raised for bad input.

Every error a user can cause is an :class:`InputError` (a ``ValueError``) whose message says
what was wrong and what was expected; the command line turns it into one line on stderr and
exit status 2.
"""

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input: the message says what was wrong and what was expected."""
