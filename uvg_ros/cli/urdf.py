"""``uvg-ros urdf``: the design's URDF (``uvg_ros.model.urdf``) on stdout or in a file."""

from __future__ import annotations

from pathlib import Path

from uvg_ros.cli.arguments import add_params
from uvg_ros.errors import UvgError
from uvg_ros.model import params as params_mod
from uvg_ros.model.urdf import urdf_text
from uvg_ros.ros.output_paths import check_file


def add_arguments(parser) -> None:
    add_params(parser, "biped parameter file (YAML) of the design")
    parser.add_argument("-o", "--output", metavar="FILE",
                        help="write the URDF to FILE (default: print it)")


def _check_output(path: Path) -> None:
    """Refuse an output path that cannot be written, before any work: in a directory
    that exists (this command makes none), writable as ``output_paths`` tries it (a
    write, not permission bits, which say yes to root under /proc)."""
    if not path.is_dir() and not path.parent.is_dir():
        raise UvgError(f"{path}: directory {path.parent} does not exist")
    check_file(path)


def run(args) -> int:
    output = Path(args.output) if args.output else None
    if output is not None:
        _check_output(output)
    text = urdf_text(params_mod.load(args.params))
    if output is None:
        print(text, end="")
        return 0
    try:
        output.write_text(text)
    except OSError as err:
        raise UvgError(f"{output}: cannot write ({err.strerror})") from None
    return 0
