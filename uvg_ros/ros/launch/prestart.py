"""What ``uvg-ros run`` checks and claims before any node starts: the arguments, the run
file, the design and the NMPC's trajectory (:func:`describe`), the live view's port, the
bag and its log directory (claimed exclusively, released again when no node started), and
the line that names the run's DDS domain. Everything here fails with one UvgError line
and leaves nothing behind."""

from __future__ import annotations

import os
import socket
from pathlib import Path

from uvg_ros.control.modes import parse_schedule
from uvg_ros.errors import UvgError
from uvg_ros.model import params as biped_params
from uvg_ros.optim.trajectory_file import load as load_trajectory
from uvg_ros.ros.bag import earlier_recording
from uvg_ros.ros.launch.commands import plan_rest, plan_start, schedule_text
from uvg_ros.ros.node_params import COMMANDER, MODES_CONTROLLER
from uvg_ros.ros.output_paths import CreatedDirectories, check_bag
from uvg_ros.ros.run_description import (
    LIVE_HOST,
    RunDescription,
    default_params_file,
    describe_run,
)

CLAIM_FILE = "launcher.pid"  # created first, exclusively: the directory is this run's


def port_in_use(host: str, port: int) -> str | None:
    """Why the live view could not listen on ``host:port`` (None: it could), found by
    binding it for a moment before any node starts: the live view's own server starts
    only after the recorder, and would fail with a bag begun. SO_REUSEADDR, as servers
    bind: a port left in TIME_WAIT is free, one a process listens on is not."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as err:
            return err.strerror or str(err)
    return None


def domain_line(domain: int, asked: int | None, environ=os.environ) -> str:
    """The line that says, before any node starts, which DDS domain the run has, and
    that an exported ROS_DOMAIN_ID is not it unless asked for with --domain."""
    line = f"uvg-ros run: DDS domain {domain}"
    if asked is not None:
        return line + " (--domain)"
    exported = environ.get("ROS_DOMAIN_ID")
    if exported:
        return line + f" (a free one; the exported ROS_DOMAIN_ID={exported} is not used " \
            "unless given as --domain)"
    return line + " (a free one)"


def describe(args, domain_id: int | None = None) -> RunDescription:
    """The run ``args`` ask for (``run_description.describe_run``), its biped design and
    controller files checked before anything starts. Raises UvgError."""
    unbounded = getattr(args, "unbounded", False)
    if args.steps is not None and args.steps < 1:
        raise UvgError(f"--steps must be >= 1 (got {args.steps}); --unbounded for a run "
                       "without a step limit")
    timeout = getattr(args, "timeout", None)
    if timeout is not None and not timeout > 0:  # NaN too
        raise UvgError(f"--timeout must be > 0 s (got {timeout:g})")
    live = getattr(args, "live", None)
    if live is not None and not 1 <= live <= 65535:
        raise UvgError(f"--live: port must be in 1..65535 (got {live})")
    if live is not None and (why := port_in_use(LIVE_HOST, live)):
        raise UvgError(f"--live {live}: {LIVE_HOST}:{live} is in use ({why}); give another "
                       "port")
    from_rest = getattr(args, "from_rest", False)
    command = getattr(args, "command", None)
    if from_rest and command is None and args.params is None:
        raise UvgError("--from-rest needs --command SCHEDULE (e.g. \"0.30@0 stop@10\") or "
                       "a run file with walk_commander.command")
    command = schedule_text(command) if command is not None else None
    params_path = Path(args.params) if args.params is not None else default_params_file()

    def described(command=command, start=None, rest=None):
        return describe_run(params_path, steps=0 if unbounded else args.steps,
                            bag=args.bag, live_port=live,
                            launcher_listens=True, domain_id=domain_id,
                            mode=getattr(args, "mode", None),
                            compose=getattr(args, "compose", None), command=command,
                            start=start, rest=rest)

    description = described()
    if from_rest and description.run_file.controller != MODES_CONTROLLER:
        raise UvgError(f"--from-rest needs the mode manager: give --command, or a run file "
                       f"whose controller is modes ({description.run_file.path} has "
                       f"{description.run_file.controller})")
    if description.run_file.values["biped_sim"]["steps"] == 0 and not unbounded and \
            not from_rest:
        raise UvgError(f"{description.run_file.path}: biped_sim.steps is 0 (no step "
                       "limit): give --steps N, or --unbounded to walk without one")
    # Refused here, before any node starts: the recorder would refuse the bag only after
    # the other nodes had started, and the node logs of the earlier run would be lost.
    if (reason := earlier_recording(description.bag)) is not None:
        raise UvgError(f"{reason}; give another --bag")
    logs = description.bag.with_suffix(".logs")
    if logs.is_dir() and any(logs.iterdir()):
        raise UvgError(f"{logs}: holds an earlier run's logs; give another --bag")
    check_bag(description.bag, logs)
    design = biped_params.load(description.biped_file)  # one line here, not one per node
    if description.run_file.controller == MODES_CONTROLLER:
        text, start = commanded_start(description, command, from_rest,
                                      getattr(args, "plans", None))
        description = described(text, *start)
    if description.run_file.controller == "nmpc":
        # NMPC's trajectory must load and be solved for this design.
        load_trajectory(Path(description.node("nmpc_controller")
                             .overrides["trajectory_file"]), design)
    return description


def commanded_start(description: RunDescription, command: str | None, from_rest: bool,
                    plans_dir=None):
    """(schedule, (start, rest)) of a run with speed commands (``launch.commands``): the
    schedule from ``--command`` or the file's walk_commander.command; on UVG's cycle,
    start = (a* deg, speed) and rest None; from rest, start None and rest the plans'
    files and the sim-time bound."""
    if description.run_file.values["biped_sim"]["mode"] != "lockstep":
        raise UvgError("speed commands play at sim time on /clock, which biped_sim "
                       "publishes in lockstep mode only: drop --mode realtime")
    values = description.run_file.values
    text = values[COMMANDER]["command"] if command is None else command
    manager = values["mode_manager"]
    try:
        schedule = parse_schedule(text) if text.strip() else []
    except UvgError as err:
        raise UvgError(f"{description.run_file.path}: {COMMANDER}: parameter 'command': "
                       f"{err}") from None
    if from_rest:
        initiation, stopping, bound = plan_rest(
            description.biped_file, manager, schedule, manager["a_star_deg"],
            manager["ramp_deg_per_step"], plans_dir)
        # the file's biped_sim.max_time, when it sets one, bounds the run instead
        given = values["biped_sim"]["max_time"]
        return text, (None, (initiation, stopping, 0.0 if given else bound))
    return text, (plan_start(description.biped_file, manager, schedule,
                             manager["a_star_deg"], manager["ramp_deg_per_step"]), None)


def claim_logs(logs: Path, made: CreatedDirectories | None = None):
    """Make ``logs`` this run's log directory, or UvgError if another run has it: its
    ``launcher.pid`` (this process's id) is created exclusively. ``describe`` refuses a
    directory holding logs; this settles the race of two runs given one ``--bag`` at
    once, before either starts a node. The directories made go into ``made``."""
    (made or CreatedDirectories()).make(logs)
    try:
        fd = os.open(logs / CLAIM_FILE, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        raise UvgError(f"{logs}: holds another run's logs; give another --bag") from None
    with os.fdopen(fd, "w") as claim:
        claim.write(f"{os.getpid()}\n")


def release_logs(logs: Path, made: CreatedDirectories):
    """Undo :func:`claim_logs` and the bag's parent directories of a run that started no
    node: a retry with the same ``--bag`` is then not refused."""
    (logs / CLAIM_FILE).unlink(missing_ok=True)
    made.undo()
