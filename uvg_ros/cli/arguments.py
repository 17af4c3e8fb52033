"""Command-line options that several ``uvg-ros`` commands share."""

from __future__ import annotations

BIPED_FILE_HELP = "biped parameter file (YAML) of the active biped"


def add_params(parser, help: str = BIPED_FILE_HELP, metavar: str = "FILE") -> None:
    """The required ``--params FILE`` option: the biped parameter file."""
    parser.add_argument("--params", required=True, metavar=metavar, help=help)


def add_cluster(parser) -> None:
    """``--workers K`` (a LocalCluster on 127.0.0.1; 1: in this process) or
    ``--scheduler ADDRESS`` (an existing Dask cluster): where the evaluations run
    (``uvg_ros.parallel.evaluation_client``)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="K",
                       help="Dask LocalCluster worker processes on 127.0.0.1 (default 2; "
                            "1: in this process, no Dask)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="an existing Dask scheduler (e.g. tcp://host:8786)")
