"""``uvg-ros``: the command line. One module per subcommand, registered in COMMANDS.

Exit codes: 0 success; 1 no gait found (``--json`` mode, which prints
``{"found": false, ...}``); 2 bad input or any other ``UvgError`` (one line
``uvg-ros: error: <message>`` on stderr, never a traceback) and argparse usage errors;
3 ``analyze`` of a recording that lacks a topic (its figures "unavailable", one warning
line per topic; ``--allow-partial`` gives 0); 141 (128 + SIGPIPE) when stdout is closed
early (``uvg-ros ... | head``): silent, the status a shell shows for any command a
closed pipe stopped, so ``set -o pipefail`` scripts see what ``cat`` would give them,
and not 0, since the output was not all delivered; 130 when SIGINT or SIGTERM stopped
the command (one line saying so, ``cli.stopping``).
Slopes on the command line are in degrees, negative downhill.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from dataclasses import dataclass

from uvg_ros import progress
from uvg_ros.cli import stopping
from uvg_ros.errors import UvgError


@dataclass(frozen=True)
class Command:
    """A subcommand in ``module``: ``add_arguments(parser)`` declares it,
    ``run(args) -> exit code`` runs it. The module is imported only for the command
    that is run (each command's imports cost up to a second: numpy, casadi,
    matplotlib, rclpy), so ``uvg-ros run`` or ``--help`` does not pay for the others."""

    help: str
    module: str
    add_arguments_name: str = "add_arguments"
    run_name: str = "run"

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        getattr(importlib.import_module(self.module), self.add_arguments_name)(parser)

    def run(self, args: argparse.Namespace) -> int:
        return getattr(importlib.import_module(self.module), self.run_name)(args)


#: The exit code of a command stopped by SIGINT or SIGTERM (128 + SIGINT, as a shell
#: shows for a Ctrl-C).
EXIT_STOPPED = 130
#: ``uvg-ros analyze``'s exit code for a recording without a topic (``analyze.PARTIAL``).
ANALYZE_PARTIAL = 3


# ------------------------------------------------------------------------------ table
COMMANDS: dict[str, Command] = {
    "passive": Command("passive gaits: fixed point, stability, slope scan",
                       "uvg_ros.cli.passive"),
    "torso": Command("torso design for UVG: u_c over the cycle, equilibria, margin",
                     "uvg_ros.cli.walk", "torso_arguments", "torso"),
    "walk": Command("walk the active biped on level ground (library simulator)",
                    "uvg_ros.cli.walk", "walk_arguments", "walk_command"),
    "run": Command("run the ROS 2 stack (simulator, controller, COT monitor, recorder)",
                   "uvg_ros.ros.launch.launcher"),
    "analyze": Command("analyse a recorded run (MCAP) offline: speed, COT, torques, plots "
                       f"(exit {ANALYZE_PARTIAL} if a topic is missing)",
                       "uvg_ros.ros.analyze"),
    "bag": Command("recordings: recover the MCAP file of a killed recorder (every complete "
                   "chunk)", "uvg_ros.ros.bag"),
    "design": Command("design search: maximise the stable passive range under goals "
                      "(differential evolution on Dask)", "uvg_ros.cli.design"),
    "topt": Command("trajectory optimisation of one periodic step at a given speed (TOPT)",
                    "uvg_ros.cli.topt"),
    "benchmark": Command("Algorithm 1: UVG against TOPT+NMPC across speeds (results, CSV, "
                         "figures; parallel on Dask, resumable)", "uvg_ros.cli.benchmark"),
    "report": Command("write docs/RESULTS.md (the paper's numbers next to ours) from a "
                      "benchmark's results", "uvg_ros.cli.benchmark",
                      "add_report_arguments", "run_report"),
    "basin": Command("basin of attraction of UVG's cycle and its passive gait, per "
                     "section direction (Dask)", "uvg_ros.cli.basin"),
    "robustness": Command("disturbances side by side: pushes, model error, sensing, motor "
                          "limits and lag; survival per controller (Dask, resumable)",
                          "uvg_ros.cli.robustness"),
    "urdf": Command("the design's URDF (for /robot_description, RViz, Foxglove's 3D panel)",
                    "uvg_ros.cli.urdf"),
}


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The parser; only the subcommand named in ``argv`` (default: sys.argv) gets its
    arguments: the other modules are not imported."""
    words = sys.argv[1:] if argv is None else list(argv)
    chosen = next((w for w in words if not w.startswith("-")), None)
    parser = argparse.ArgumentParser(
        prog="uvg-ros",
        description="UVG control of a planar kneed biped: tools on the library core.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, command in COMMANDS.items():
        p = sub.add_parser(name, help=command.help, description=command.help)
        if name == chosen:
            command.add_arguments(p)
        p.add_argument("--quiet", action="store_true",
                       help="no progress lines on stderr (errors and warnings still)")
        p.set_defaults(_run=command.run)
    return parser


def main(argv=None) -> int:
    """Console-script entry point; returns the exit code."""
    args = build_parser(argv).parse_args(argv)
    if args.quiet:
        progress.configure(quiet=True)
        os.environ["UVG_ROS_QUIET"] = "1"  # and the nodes `run` starts
    try:
        with stopping.on_signals():
            code = args._run(args)
        sys.stdout.flush()  # here, not at exit, so that a closed pipe is caught below
        return code
    except UvgError as err:
        print(f"uvg-ros: error: {err}", file=sys.stderr)
        return 2
    except stopping.Stopped as stop:  # a command with nothing finished to keep
        print(f"uvg-ros {args.command}: {stop}", file=sys.stderr)
        return EXIT_STOPPED
    except BrokenPipeError:
        # The reader went away (``| head``). Python flushes stdout again at exit: point it
        # at /dev/null so that flush cannot fail a second time.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return 128 + signal.SIGPIPE


if __name__ == "__main__":
    sys.exit(main())
