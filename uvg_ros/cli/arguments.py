"""Command-line options that several ``uvg-ros`` commands share."""

from __future__ import annotations

BIPED_FILE_HELP = "biped parameter file (YAML) of the active biped"


def add_params(parser, help: str = BIPED_FILE_HELP, metavar: str = "FILE") -> None:
    """The required ``--params FILE`` option: the biped parameter file."""
    parser.add_argument("--params", required=True, metavar=metavar, help=help)
