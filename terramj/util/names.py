"""The one message for a name that is not among the valid ones."""

from __future__ import annotations

__all__ = ["check_name", "unknown_name"]


def unknown_name(what: str, name, valid, plural: str | None = None) -> str:
    """``unknown WHAT 'name'; valid WHATs: a, b, c`` (``plural`` where it is not WHAT + s)."""
    return f"unknown {what} {name!r}; valid {plural or what + 's'}: {', '.join(map(str, valid))}"


def check_name(what: str, name, valid, plural: str | None = None):
    """``name`` if it is one of ``valid``, else ValueError with :func:`unknown_name`."""
    try:
        known = name in valid
    except TypeError:  # an unhashable value is no name
        known = False
    if not known:
        raise ValueError(unknown_name(what, name, valid, plural))
    return name
