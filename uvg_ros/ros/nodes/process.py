"""``run``: the start-up and shutdown sequence behind each node's ``main``.

Shutdown: SIGINT and SIGTERM set a stop flag (Python handlers; rclpy is initialised
with ``SignalHandlerOptions.NO``), the spin loop returns, and the node's ``close``
runs with the context still alive, so the simulator can publish its final status and
the recorder can take what is still queued and finalise its file. rclpy's own
handlers would shut the context down first. ``ExternalShutdownException`` (the
context shut down by someone else) ends the loop the same way.

Started by ``uvg-ros run`` (``LAUNCHER_PID`` in the environment), a node asks the kernel
for SIGTERM when the launcher ends (``prctl(PR_SET_PDEATHSIG)``, Linux), so it stops,
cleanly, even when the launcher is killed with SIGKILL and can stop nobody itself.

Executor: rclpy's EventsExecutor by default (parameter ``executor``, see
``node_params.EXECUTOR``): its waiting and dispatch are C++, where the
SingleThreadedExecutor rebuilds a wait set in Python for every callback; the latter
stays selectable for comparison (``benchmarks/bench_graph.py``). ``run`` can host several
nodes on one executor in one process (the composed control loop,
``nodes.control_loop``).

Scheduling: a node may ask for SCHED_FIFO (``realtime_priority``; biped_sim in realtime
mode, the controllers): ``run`` applies the highest asked of its nodes to every thread of
the process once they are built (:func:`apply_realtime_priority`), or logs one warning
where the system refuses it.

The realtime tick schedule and the loop's rules: ``uvg_ros.ros.graph.loop_protocol``.

Errors a user can fix (``UvgError``: a bad parameter, a missing file) print one line,
``<node>: <message>``, and exit with status 1; anything else is a bug and keeps its
traceback.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from uvg_ros.errors import ParameterError, UvgError
from uvg_ros.ros import compat, rosenv
from uvg_ros.ros.node_settings import DEFAULT_EXECUTOR
from uvg_ros.ros.nodes.common import EXIT_ERROR, EXIT_OK
from uvg_ros.ros.nodes.parameters import check_params_files
from uvg_ros.ros.nodes.scheduling import apply_realtime_priority, apply_sched_slice
from uvg_ros.ros.run_description import (
    LAUNCHER_PID,
)
from uvg_ros.ros.teardown import end_process, exit_without_teardown, teardown_within

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


#: How long (s) the run loop lets the executor dispatch callbacks before it looks at the
#: node's ``finished`` and the stop flag again (a signal's Python handler runs at the
#: next callback or at the slice's end).
SPIN_SLICE_S = 0.01


def spin_slice(executor, seconds: float = SPIN_SLICE_S):
    """Run ``executor``'s callbacks for ``seconds`` in its own loop (C++ for the
    EventsExecutor). ``spin_once`` returns to Python after every callback: in lockstep,
    with a callback per message, that costs the loop ~7 % of its rate
    (docs/perf/ros_graph_2026-12.md). A fresh future each time: the executor adds a
    done-callback to the one it is given, which a shared never-done future would
    collect for the whole run."""
    executor.spin_until_future_complete(Future(), timeout_sec=seconds)


def make_executor(kind: str = DEFAULT_EXECUTOR, context=None):
    """An rclpy executor: ``events`` (EventsExecutor, rclpy.experimental) or
    ``single_threaded``."""
    if kind == "events":
        from rclpy.experimental.events_executor import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single_threaded":
        return SingleThreadedExecutor(context=context)
    raise ParameterError(f"unknown executor {kind!r} (events or single_threaded)")


# --------------------------------------------------------------------------- running


def die_with_launcher() -> bool:
    """When started by ``uvg-ros run``: SIGTERM to this process when the launcher ends.

    Takes ``LAUNCHER_PID`` out of ``os.environ``. Returns False if the launcher has
    already gone (between its fork and this call), True otherwise. The death signal is
    the kernel's, so it comes even after a SIGKILL of the launcher (strictly: when the
    launcher's thread that started this process ends, its main thread); SIGTERM is a
    signal every node stops on cleanly (the recorder finalises its file). Set here
    rather than in a Popen ``preexec_fn``: the launcher has threads by then (DDS,
    OpenBLAS), and Python code between fork and exec may deadlock on their locks; the
    getppid check covers the moment between the fork and this call."""
    launcher = os.environ.pop(LAUNCHER_PID, "")
    if not launcher or not sys.platform.startswith("linux"):
        return True
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_PDEATHSIG) failed")
    # Asked after prctl: a launcher that died before it is no longer our parent.
    return os.getppid() == int(launcher)


class _Stop:
    requested = False
    signal_name = ""


def _start(classes, node_name: str, argv: list[str], nodes: list) -> int | None:
    """rclpy and the nodes of ``classes``, appended to ``nodes`` as they are made;
    EXIT_ERROR (and one stderr line) when they cannot start, else None."""
    if not die_with_launcher():  # after the handlers: its SIGTERM is a clean stop
        print(f"{node_name}: uvg-ros run ended before this node started", file=sys.stderr)
        return EXIT_ERROR
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except compat.RCLError as err:
        first = str(err).split(", at ")[0]
        print(f"{node_name}: cannot start: {first}", file=sys.stderr)
        return EXIT_ERROR
    for cls in classes:
        try:
            nodes.append(cls())
        except UvgError as err:
            message = str(err)
            name = getattr(cls, "NAME", node_name) or node_name
            if not message.startswith(f"{name}:"):
                message = f"{name}: {message}"
            print(message, file=sys.stderr)
            return EXIT_ERROR
    return None


def _schedule(nodes: list):
    """The process's scheduling, once the nodes (and so their DDS threads) exist:
    SCHED_FIFO at the highest priority a node asks for, else short slices for the loop's
    nodes."""
    main = nodes[0]
    priority = max(getattr(n, "realtime_priority", 0) for n in nodes)
    if apply_realtime_priority(priority, main.get_logger().warning):
        main.get_logger().info(f"SCHED_FIFO priority {priority} for this process")
        for node in nodes:  # for the nodes that report it (biped_sim's status)
            if hasattr(node, "applied_priority"):
                node.applied_priority = priority
        return
    slice_us = min((n.sched_slice_us for n in nodes if getattr(n, "sched_slice_us", 0)),
                   default=0)
    if apply_sched_slice(slice_us, main.get_logger().warning):
        main.get_logger().info(f"scheduler slice {slice_us} us for this process")


def _spin(nodes: list, stop: _Stop) -> int:
    """Spin ``nodes`` on one executor until the first is finished or a signal stops
    them, close each, and return the exit status."""
    main = nodes[0]
    executor = make_executor(getattr(main, "values", {}).get("executor", DEFAULT_EXECUTOR))
    for node in nodes:
        if not isinstance(executor, SingleThreadedExecutor):
            compat.info_callbacks_as_pairs(node)
        executor.add_node(node)
    reason = "finished"
    try:
        while not main.finished:
            if stop.requested:
                reason = stop.signal_name
                break
            spin_slice(executor)
    except ExternalShutdownException:
        reason = "context shut down"
    for node in nodes:
        node.close(reason, lambda timeout: executor.spin_once(timeout_sec=timeout))
    return next((n.exit_code for n in nodes if n.exit_code), EXIT_OK)


def run(node_class, node_name: str, args=None) -> int:
    """Create ``node_class()`` and spin it until it is ``finished`` or a signal stops it.

    ``node_class`` may be a sequence of classes: their nodes share one executor in this
    process (the first one's ``executor`` parameter picks it) and the process ends when
    the first is finished. A node provides ``finished`` (bool), ``exit_code`` and
    ``close(reason, spin)``, called once with the context still alive (``spin(timeout_s)``
    runs callbacks, e.g. to take queued messages), the first node's first. The process
    then tears DDS down and ends with the exit status (the first non-zero of the nodes',
    in order; ``teardown.end_process``); a bad parameter file returns EXIT_ERROR before
    anything starts, and a bug propagates with its traceback."""
    classes = list(node_class) if isinstance(node_class, (list, tuple)) else [node_class]
    rosenv.prepare_current_process()  # the ament index needs AMENT_PREFIX_PATH
    argv = list(sys.argv if args is None else args)
    stop = _Stop()
    try:
        for cls in classes:
            check_params_files(getattr(cls, "NAME", node_name) or node_name, argv)
    except UvgError as err:
        print(f"{node_name}: {err}", file=sys.stderr)
        return EXIT_ERROR

    def on_signal(signum, _frame):
        stop.requested = True
        stop.signal_name = signal.Signals(signum).name

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, on_signal)
    nodes: list = []
    code = EXIT_ERROR
    bug: BaseException | None = None
    try:
        failed = _start(classes, node_name, argv, nodes)
        if failed is not None:
            return failed
        _schedule(nodes)
        code = _spin(nodes, stop)
        return code
    except BaseException as err:  # a bug: it keeps its traceback (after the teardown)
        bug = err
        raise
    finally:
        def teardown():
            for node in reversed(nodes):
                try:
                    node.destroy_node()
                except Exception:  # noqa: BLE001 (the context may already be gone)
                    pass
            rclpy.try_shutdown()

        if not teardown_within(teardown):  # everything of the run is written by now
            exit_without_teardown(node_name, code)
        # And the process ends here, past its DDS teardown, without Python's own
        # finalisation (the executor's destructor, rclpy's exit handlers), where a node
        # that had torn down could sit past the launcher's grace and be killed.
        if bug is None:
            end_process(code)
