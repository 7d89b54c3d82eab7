"""
seeds.py
--------

The one seed syntax of every command, benchmark and script that takes seeds:
``A:B`` is the seeds A (inclusive) to B (exclusive), as Python's ``range``;
a bare ``N`` is the one seed N; items join with commas (``0:50,60:100``).
"""

from __future__ import annotations

from usd_autorig.errors import InputError

__all__ = ["SYNTAX", "parse_seed_range", "parse_seeds"]

#: the syntax, for help texts
SYNTAX = "A:B (A inclusive to B exclusive) or N, comma-separated"


def parse_seeds(text: str, option: str = "--seeds") -> tuple[int, ...]:
    """The seeds ``text`` names, in the order given, each once.

    Raises
    ------
    InputError
        On anything but ``A:B`` / ``N`` items with ``0 <= A < B``, or a seed named twice.
    """
    seeds: list[int] = []
    for item in str(text).split(","):
        a, colon, b = item.strip().partition(":")
        try:
            lo = int(a)
            hi = int(b) if colon else lo + 1
        except ValueError:
            raise InputError(f"{option} {text!r}: expected {SYNTAX}, e.g. 0:50") from None
        if lo < 0 or hi <= lo:
            raise InputError(f"{option} {text!r}: expected 0 <= A < B in every A:B")
        seeds.extend(range(lo, hi))
    if len(set(seeds)) != len(seeds):
        raise InputError(f"{option} {text!r}: a seed is named twice")
    return tuple(seeds)


def parse_seed_range(text: str, option: str = "--seeds") -> range:
    """The contiguous seeds ``text`` names (one ``A:B`` or ``N``), as a ``range``."""
    seeds = parse_seeds(text, option)
    if list(seeds) != list(range(seeds[0], seeds[-1] + 1)):
        raise InputError(f"{option} {text!r}: expected one contiguous range A:B")
    return range(seeds[0], seeds[-1] + 1)
