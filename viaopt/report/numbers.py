"""Numbers as the reports print them (no viaopt imports)."""

from __future__ import annotations


def signed_percent(x: float, digits: int = 1) -> str:
    """``x`` [%] with its sign, ``digits`` decimals and `` %``; a value that rounds to zero prints as
    ``0.0 %`` (never ``-0.0 %`` or ``+0.0 %``: a change too small to show has no direction)."""
    text = f"{x:+.{digits}f}"
    if float(text) == 0.0:
        return f"{0.0:.{digits}f} %"
    return f"{text} %"


def change_percent(new: float, old: float, digits: int = 1) -> str | None:
    """The change from ``old`` to ``new`` as :func:`signed_percent` of ``100 (new/old − 1)``; None where
    ``old`` is 0 (no relative change)."""
    return signed_percent(100.0 * (new / old - 1.0), digits) if old else None
