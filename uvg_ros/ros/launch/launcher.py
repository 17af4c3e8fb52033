"""``uvg-ros run``: the whole stack as separate processes, without a launch system.

1. Pick the DDS domain, the run's own whatever the environment (an exported
   ``ROS_DOMAIN_ID`` is not used): a free one (``rosenv.free_domain_id``), or the
   ``--domain N`` asked for, refused when in use (``domain.claim_domain``). A domain is in
   use when another process holds its machine-wide lock file (``rosenv``: every
   ``uvg-ros run`` and the tests hold theirs for as long as they use it) or when a DDS
   participant on this machine is in it: a free domain with UDP ports of its RTPS range
   bound (``rosenv.domain_ports_in_use``, instant) is skipped; ``--domain N`` with ports
   bound is refused when a DDS discovery probe (``nodes.run_listener.domain_nodes``,
   ``PROBE_S``) names ROS nodes in it. Where the kernel's socket tables cannot be read,
   the probe decides alone. Refusing rather than
   tagging every message with a run id: the run's topics carry standard messages
   (``sensor_msgs/JointState``, ``rosgraph_msgs/Clock``) with no field for one, and
   every node, the bag and Foxglove would have to filter; a domain of its own isolates
   the run at the DDS level, for all of them at once. Discovery stays on localhost.
2. Describe the run (``run_description.describe_run``, the same description
   ``launch/uvg.launch.py`` uses: the parameter file checked, the nodes and their
   parameters) and check the biped design, before starting anything. A bag that holds
   a recording already, or a log directory that holds a run's logs, is refused: a run
   never overwrites an earlier one (``prestart.claim_logs``).
3. Start recorder, cot_monitor, the controller node, with ``--live`` the live view
   (``nodes.live_view``), and biped_sim (each ``python -m uvg_ros.ros.nodes.<node>
   --ros-args --params-file FILE -p ...``) in their own sessions, logs and
   ``pids.json`` (the processes and the domain) in ``<bag>.logs/``. biped_sim waits until
   the others subscribe, so the recording starts with the first state. Each node dies
   with this process (SIGTERM from the kernel, ``nodes.process.die_with_launcher``), even
   if this process is killed with SIGKILL.
4. Wait for biped_sim to end the run (N steps, a failure, a controller timeout), watching
   ``/sim_status`` and ``/cot_report`` from a node of its own (``nodes.run_listener``),
   and the graph every ``GRAPH_CHECK_S``: only the run's own node may publish on each
   of its topics. A node that dies early, a signal, or ``--timeout`` stops the run.
5. Stop the rest with SIGINT, all at once (the recorder drains until the others are gone,
   then finalises the bag), SIGKILL only after a grace period.
6. Print the summary (status, steps, speed, COT, bag, messages recorded vs published,
   domain) and ``problems``, one line each (also on stderr): a node that exited non-zero
   (with the last error line of its log), a foreign publisher, commands biped_sim
   rejected from a publisher that is not the run's controller (``foreign_rejected``), a
   lost message (recorded < published). Exit 0 only when the run is done without a
   problem; a done run with problems has status ``failed``. The process then ends
   without its listener's DDS teardown (``teardown.end_process``): its nodes are gone,
   and Fast DDS can deadlock there.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from contextlib import ExitStack

from uvg_ros import progress
from uvg_ros.io.jsonsafe import plain
from uvg_ros.ros import rosenv, topics
from uvg_ros.ros.launch.domain import claim_domain
from uvg_ros.ros.launch.prestart import claim_logs, describe, domain_line, release_logs
from uvg_ros.ros.launch.summary import print_summary, summarize
from uvg_ros.ros.launch.supervision import (
    DEFAULT_GRACE_S,
    GRACE_S,
    exit_text,
    fifo_priority,
    last_error_line,
    log_line,
    scheduler_slice_us,
)
from uvg_ros.ros.node_params import CONTROLLERS, ESTIMATOR
from uvg_ros.ros.node_settings import MODES
from uvg_ros.ros.output_paths import CreatedDirectories
from uvg_ros.ros.run_description import (
    LAUNCHER_PID,
    LIVE_HOST,
    LIVE_PORT,
    NodeLaunch,
    RunDescription,
)
from uvg_ros.ros.teardown import end_process

#: Exit codes: 0 done; 1 the run ended otherwise (failure, timeout, a node died);
#: 2 bad input (cli.py's convention for UvgError); 130 interrupted.
EXIT_DONE, EXIT_RUN_FAILED, EXIT_INTERRUPTED = 0, 1, 130
#: The launcher's record of its processes, in the run's log directory.
PIDS_FILE = "pids.json"
#: Interval of the listener's publisher check during the run (wall), s.
GRAPH_CHECK_S = 0.5


def add_arguments(parser):
    parser.add_argument("--params", metavar="FILE", default=None,
                        help="ROS 2 parameter file of the run (default: config/uvg.yaml)")
    bound = parser.add_mutually_exclusive_group()
    bound.add_argument("--steps", type=int, metavar="N", default=None,
                       help="heelstrikes to simulate, N >= 1 (default: the file's "
                            "biped_sim.steps)")
    bound.add_argument("--unbounded", action="store_true",
                       help="no step limit: walk until a failure, --timeout or Ctrl-C "
                            "(a file's biped_sim.steps 0 needs it too)")
    parser.add_argument("--bag", metavar="PATH",
                        help="where to record: a bag directory (rosbag2's layout: "
                             "metadata.yaml and split .mcap files), one MCAP file if PATH "
                             "ends in .mcap (default: the directory bags/<params>-<time>-<pid>)")
    parser.add_argument("--timeout", type=float, metavar="S", default=600.0,
                        help="wall-clock limit of the whole run, S > 0 (default 600 s)")
    parser.add_argument("--domain", type=int, metavar="N", default=None,
                        help="ROS_DOMAIN_ID of the run, refused when in use (default: a free "
                             "one; an exported ROS_DOMAIN_ID is not used)")
    parser.add_argument("--live", type=int, nargs="?", const=LIVE_PORT, default=None,
                        metavar="PORT",
                        help="serve a live view (Foxglove WebSocket) on 127.0.0.1:PORT "
                             f"(default port {LIVE_PORT}); off without --live")
    parser.add_argument("--mode", choices=MODES, default=None,
                        help="biped_sim's mode: lockstep (wait for each command) or realtime "
                             "(one control period per tick of the wall clock); default: the "
                             "file's biped_sim.mode")
    parser.add_argument("--compose", action=argparse.BooleanOptionalAction, default=None,
                        help="biped_sim and the controller as nodes of one process "
                             "(--no-compose: a process each, as deployed); default: the "
                             "file's compose")
    parser.add_argument("--command", metavar="SCHEDULE|FILE", default=None,
                        help="speed commands at sim seconds, e.g. \"0.30@0 0.40@8\" (m/s; "
                             "stop@T), or a file of them: the mode manager walks UVG at "
                             "each speed from the next heelstrike, refusing speeds outside "
                             "the design's band (default: the file's walk_commander.command "
                             "when its controller is modes)")
    parser.add_argument("--from-rest", action="store_true",
                        help="start standing in static double support: a speed starts the "
                             "initiation plan, stop@T ends at rest (the run is done then)")
    parser.add_argument("--plans", metavar="DIR", default=None,
                        help="--from-rest: directory of the initiation and stopping plans "
                             "(default: config/)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args) -> int:
    """Entry point of ``uvg-ros run``."""
    begun = time.monotonic()  # the wall-time split's start (summary.wall_split)
    rosenv.prepare_current_process()  # the ament index (share config/) and the listener
    # The listener's and the probe's discovery stays on loopback like the nodes'.
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    domain = None
    try:
        description = describe(args)  # bad input fails before any domain is probed
        domain = claim_domain(getattr(args, "domain", None))
        description = description.in_domain(domain)
        if not args.json and not progress.quiet():
            print(domain_line(domain, getattr(args, "domain", None)), file=sys.stderr,
                  flush=True)
        if description.live_port is not None and not args.json:
            print(f"live view: ws://{LIVE_HOST}:{description.live_port} (Foxglove: Open "
                  "connection -> Foxglove WebSocket; subprotocol foxglove.sdk.v1 only: "
                  "Lichtblick after December 2025, not older)", flush=True)
        launch = Launch(description, domain, args.timeout)
        launch.begun = begun
        if not args.json and not progress.quiet():  # biped_sim's start-up (code generation)
            launch.progress = lambda line: print(f"biped_sim: {line}", file=sys.stderr,
                                                 flush=True)
        summary = launch.execute()
    except KeyboardInterrupt as stop:  # a signal before the run's own handler was set
        # (cli.main turns SIGTERM into a KeyboardInterrupt too, naming its signal)
        name = getattr(stop, "signal", signal.SIGINT).name
        print(f"uvg-ros run: stopped by {name} before any node started", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if domain is not None:
            rosenv.release_domain_id(domain)
    if args.json:
        print(json.dumps(plain(summary), allow_nan=False))
    else:
        print_summary(summary)
    for problem in summary["problems"]:
        print(f"uvg-ros run: {problem}", file=sys.stderr)
    if summary["status"] == "interrupted":
        print(f"uvg-ros run: {interrupted_line(summary)}", file=sys.stderr)
    if summary["status"] == "done" and not summary["problems"]:
        code = EXIT_DONE
    else:
        code = EXIT_INTERRUPTED if summary["status"] == "interrupted" else EXIT_RUN_FAILED
    # Every node is gone and everything is written: the process ends here, without the
    # listener's DDS teardown, in which Fast DDS can deadlock holding the GIL
    # (uvg_ros.ros.teardown); rclpy's exit handlers would run into it too. A node that
    # was killed or whose teardown hung ended without it as well: the shared-memory
    # segments such processes leave go now (this process's own, still locked, with the
    # next run).
    rosenv.remove_dead_shm_segments()
    end_process(code)


def interrupted_line(summary: dict) -> str:
    """What an interrupted run left: the signal, the steps done, whether its bag is
    complete (``summary["recorded"]``: the counts of a readable, untruncated bag)."""
    bag = summary["bag"]
    if summary["recorded"] is not None:
        kept = f"the bag {bag} is closed"
    else:
        kept = f"the bag {bag} is incomplete (uvg-ros bag recover)" if bag else \
            "nothing was recorded"
    return f"{summary['detail']} after {summary['steps']} steps; {kept}"


class Launch:
    """One run of the stack (see the module docstring)."""

    def __init__(self, description: RunDescription, domain: int, timeout: float):
        self.description, self.domain, self.timeout = description, domain, timeout
        self.run_file, self.bag = description.run_file, description.bag
        self.logs = self.bag.with_suffix(".logs")
        self.procs: dict[str, subprocess.Popen] = {}
        self.stop_signal = ""
        self.status = None       # last SimStatus
        self.report = None       # last CotReport
        self.heelstrikes = 0
        self.step_periods: dict[int, float] = {}  # step index -> period (s)
        self.foreign: list[str] = []  # foreign publishers seen, one line each
        self.early_exit = ""          # the node whose early exit ended the run
        self.killed: set[str] = set()  # nodes SIGKILLed after their grace period
        self.signalled: set[str] = set()  # nodes this launcher sent SIGINT
        controller = CONTROLLERS[self.run_file.controller]
        self.publishers = {t.name: controller if t.publisher == "controller" else t.publisher
                           for t in topics.ALL}
        if self.run_file.hardware:  # the state comes from the estimator, of the sensors
            self.publishers[topics.BIPED_STATE.name] = ESTIMATOR
        self.progress = None          # callable(line) for biped_sim's start-up log lines
        self._progress_at = 0         # bytes of its log shown so far
        self.progress_done = False    # its start-up lines are all shown
        self.seen_nodes: set[str] = set()  # the run's nodes seen on the graph so far
        self.priorities: dict = {}    # node: SCHED_FIFO priority at the run's end
        self.slices: dict = {}        # node: scheduler slice (us) at the run's end
        self.walk: progress.Progress | None = None  # the walk's progress, once it runs
        # Wall clock (monotonic) of the run's phases, for the summary's split: the
        # command's start, biped_sim's start of the run as the listener heard it, the
        # loop's end (biped_sim ended, or the run was stopped), the summary.
        self.begun = time.monotonic()
        self.loop_started: float | None = None
        self.loop_ended: float | None = None
        self.finished: float | None = None
        self._walk_stack = ExitStack()

    # ------------------------------------------------------------------ processes
    def start(self, node: NodeLaunch, env: dict):
        log = open(self.logs / f"{node.name}.log", "wb")  # noqa: SIM115 (child owns it)
        # Own sessions: a Ctrl-C in the terminal reaches only this process, which stops
        # the nodes in order. LAUNCHER_PID: each node dies with this process, however it
        # ends (nodes.process.die_with_launcher), so a SIGKILL here leaves no orphans.
        self.procs[node.name] = subprocess.Popen(
            node.argv(), env={**env, **node.env, LAUNCHER_PID: str(os.getpid())},
            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=(lambda: os.nice(node.nice)) if node.nice else None)
        log.close()

    def record_pids(self):
        """``<logs>/pids.json``: this process and its nodes, for whoever must check on
        them after this process is gone."""
        record = {"launcher": os.getpid(), "domain_id": self.domain,
                  "nodes": {name: proc.pid for name, proc in self.procs.items()}}
        # through a rename: whoever polls for the file never reads half of it
        tmp = self.logs / f"{PIDS_FILE}.tmp"
        tmp.write_text(json.dumps(record, indent=1) + "\n")
        os.replace(tmp, self.logs / PIDS_FILE)

    def stop(self, *nodes: str) -> dict:
        """SIGINT to each of ``nodes`` at once, then SIGKILL to any still running after
        its grace period; their exit codes (None: not started). Stopped together, a
        run's controller and monitor take the longest one's time to stop, not the sum
        (each ~0.5 s)."""
        waiting = []
        for node in nodes:
            proc = self.procs.get(node)
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                self.signalled.add(node)
                waiting.append((node, proc, time.monotonic()
                                + GRACE_S.get(node, DEFAULT_GRACE_S)))
        for node, proc, deadline in waiting:
            try:
                proc.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                self.killed.add(node)
        return {node: self.procs[node].returncode if node in self.procs else None
                for node in nodes}

    # ------------------------------------------------------------------ the run
    def execute(self) -> dict:
        domain = self.domain
        env = rosenv.ros_environment(domain_id=domain)
        made = CreatedDirectories()
        claim_logs(self.logs, made)
        try:
            made.make(self.bag.parent)
        except BaseException:
            release_logs(self.logs, made)
            raise
        previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        started = time.monotonic()
        outcome, codes = "", {}
        names = self.description.names
        try:
            # rclpy only when a run starts: the other uvg-ros commands need no ROS.
            from uvg_ros.ros.nodes.run_listener import RunListener

            try:
                listener = RunListener(domain, self)
            except BaseException:
                release_logs(self.logs, made)  # no node started
                raise
            try:
                for node in self.description.nodes:
                    self.start(node, env)
                self.record_pids()
                try:
                    outcome = self._wait(listener, started)
                finally:
                    self.loop_ended = time.monotonic()
                    self._end_walk()
                self._check_graph(listener, final=True)
                sim_code = self.stop("biped_sim")["biped_sim"]
                alive = {n: proc.pid for n, proc in self.procs.items()
                         if n != "biped_sim" and proc.poll() is None}
                self.priorities = {n: fifo_priority(pid) for n, pid in alive.items()}
                self.slices = {n: scheduler_slice_us(pid) for n, pid in alive.items()}
                listener.spin_until(self._final_status, 2.0)
                if self._expect_report() and not self.stop_signal:
                    listener.spin_until(self._report_complete, 3.0)
                # The recorder with the others: it takes what is queued until a quiet
                # spell, 1 s while they still publish and 0.2 s once they are gone
                # (recorder.drain), so it outlives them and records what they send as
                # they stop (the COT monitor's flush). Stopped after them, it added its
                # own ~0.45 s to every run's end.
                codes = {"biped_sim": sim_code,
                         **self.stop(*(n for n in names if n != "biped_sim"))}
            finally:
                self.stop(*self.procs)
                # The listener is not torn down: run() prints the summary and ends the
                # process without it (uvg_ros.ros.teardown)
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
        self.finished = time.monotonic()
        return self._summary(outcome, codes, self.finished - started, domain)

    def _on_signal(self, signum, _frame):
        self.stop_signal = signal.Signals(signum).name

    def _wait(self, listener, started) -> str:
        checked = time.monotonic()
        while True:
            listener.spin_once(0.05)
            if self.loop_started is None and self.run_started:
                self.loop_started = time.monotonic()
            if self.stop_signal:
                return f"stopped by {self.stop_signal}"
            sim = self.procs["biped_sim"]
            if sim.poll() is not None:
                return ""
            for node, proc in self.procs.items():
                if node == "biped_sim" or proc.poll() is None or \
                        (node == CONTROLLERS[self.run_file.controller]
                         and self.run_started):
                    # a controller lost under the run is biped_sim's to end (its
                    # controller_timeout, in the recording), as on the robot
                    continue
                self.early_exit = node
                return f"{node} exited early ({exit_text(proc.returncode)})" + \
                    self.reason_of(node)
            now = time.monotonic()
            if now - checked >= GRAPH_CHECK_S:
                self._check_graph(listener)
                self._show_progress()
                checked = now
            self.report_walk()
            if now - started > self.timeout:
                return f"the run took longer than --timeout {self.timeout:g} s"

    def report_walk(self):
        """The walk's progress (``uvg_ros.progress``: a live line on a terminal, plain
        lines otherwise, nothing when quiet): steps done of those requested, from the
        heelstrikes on /gait_events and the periodic /sim_status, once biped_sim has
        started the run (its start-up lines come first)."""
        st = self.status
        if not (self.run_started or self.heelstrikes):
            return
        if self.walk is None:
            steps = self.run_file.values["biped_sim"]["steps"]
            self.walk = self._walk_stack.enter_context(
                progress.bar("uvg-ros run", total=steps or None, unit="steps"))
        done = max(self.heelstrikes, int(st.steps_completed) if st is not None else 0)
        detail = f"{float(st.sim_time):.2f} s simulated" if st is not None else ""
        if st is not None and st.status != "running":
            detail += f", {st.status}"
        self.walk.update(done, detail)

    def _end_walk(self):
        """Close the walk's progress (its final line, if it showed any)."""
        if self.walk is not None:
            self.report_walk()
        self._walk_stack.close()
        self.walk = None

    def _show_progress(self):
        """biped_sim's INFO lines until it has started the run (``SimStatus.run_started``),
        through ``progress``: what a first run spends its start-up on (code generation,
        the gait search). For people only: nothing is decided from them."""
        if self.run_started or self.progress is None or self.progress_done:
            return
        try:
            with open(self.logs / "biped_sim.log", "rb") as log:
                log.seek(self._progress_at)
                text = log.read().decode(errors="replace")
        except OSError:
            return
        complete = text[:text.rfind("\n") + 1]
        self._progress_at += len(complete.encode())
        for line in complete.splitlines():
            level, message = log_line(line)
            if level == "INFO" and not self.progress_done:
                self.progress(message)
                # its last start-up line; what follows is the run's
                self.progress_done = message.startswith("starting the run")

    @property
    def run_started(self) -> bool:
        """Whether biped_sim has started the run (its status says so, or a step came).
        Before then nothing waits on a lost controller but biped_sim's start-up timeout."""
        return bool(self.status is not None and self.status.run_started) or \
            self.heelstrikes > 0

    def interrupted_starting(self, node: str, code: int) -> bool:
        """Whether ``node`` ended on this launcher's SIGINT before it could handle one:
        killed by it, or code 1 before it ever showed on the ROS graph (SIGINT while the
        interpreter starts or imports: an interrupted C import is an ImportError)."""
        if node not in self.signalled:
            return False
        return code == -signal.SIGINT or (code == 1 and node not in self.seen_nodes)

    def _check_graph(self, listener, final: bool = False):
        self.seen_nodes |= listener.node_names()
        for line in listener.foreign_publishers(self.publishers, final):
            if line not in self.foreign:
                self.foreign.append(line)

    def reason_of(self, node: str) -> str:
        """``": <the last error line of the node's log>"``, or "" if it has none."""
        line = last_error_line(self.logs / f"{node}.log")
        return f": {line}" if line else ""

    def _final_status(self) -> bool:
        return self.status is not None and self.status.status != "running"

    def _expect_report(self) -> bool:
        return self.heelstrikes > 0

    def _report_complete(self) -> bool:
        return self.report is not None and self.report.step_index + 1 >= self.heelstrikes

    # ------------------------------------------------------------------ summary
    def _summary(self, outcome, codes, wall, domain) -> dict:
        return summarize(self, outcome, codes, wall, domain)

