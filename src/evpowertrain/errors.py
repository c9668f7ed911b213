"""User-facing errors: one line that names the field, the value and what is allowed."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

import numpy as np


class EvptError(ValueError):
    """Bad input. The message is one line, fit to show a user as it is."""


def invalid(field: str, value: object, allowed: str) -> EvptError:
    """Error for `field` holding `value`, which is not `allowed`."""
    return EvptError(f"{field} = {_short(value)} is not allowed: {allowed}")


def unknown_name(kind: str, name: str, valid: Iterable[str]) -> EvptError:
    """Error for an unrecognised name, with the closest matches and the valid names."""
    valid = sorted(valid)
    by_lower = {v.lower(): v for v in valid}
    close = [
        by_lower[c] for c in difflib.get_close_matches(name.lower(), by_lower, n=3, cutoff=0.4)
    ]
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    return EvptError(f"{kind} {name!r} is not recognised.{hint} Valid: {', '.join(valid)}")


def _short(value: object, limit: int = 60) -> str:
    if isinstance(value, float | np.floating | np.integer) and not isinstance(value, bool):
        value = value.item() if isinstance(value, np.generic) else value
        return f"{value:g}" if isinstance(value, float) else str(value)
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
