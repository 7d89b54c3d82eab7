"""
inputs.py
---------

The options every command that loads a head shares: how strictly the input's references to
other files are confined and how large an input may be (:mod:`usd_autorig.io.confine`).
"""

from __future__ import annotations

from usd_autorig.io.confine import DEFAULT_MAX_TRIANGLES

__all__ = ["add_input_arguments"]


def add_input_arguments(parser) -> None:
    """Add ``--strict`` and ``--max-triangles`` to a subcommand's parser."""
    parser.add_argument("--strict", action="store_true",
                        help="refuse an input that names a file outside its own folder (default: skip that "
                             "file with a warning)")
    parser.add_argument("--max-triangles", type=int, default=DEFAULT_MAX_TRIANGLES, metavar="N",
                        help="refuse inputs with more triangles (default %(default)s)")
