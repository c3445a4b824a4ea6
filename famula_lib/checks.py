"""Argument checks shared by every layer: one place for the message a user sees on bad input."""

from __future__ import annotations

import numbers

__all__ = ["check_int"]


def check_int(value: object, name: str, minimum: int = 1) -> int:
    """``value`` as an ``int`` if it is an integer (Python or NumPy, not a bool) >= ``minimum``; else a ValueError
    that names it: ``"<name> must be an integer >= <minimum>, got <value>"``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)
