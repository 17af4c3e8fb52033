"""Scheduling of a node's process: SCHED_FIFO at ``realtime_priority`` for every thread
(:func:`apply_realtime_priority`), or, under the normal scheduler, short EEVDF slices
(:func:`apply_sched_slice`, Linux 6.12+); a refusal is one warning and the run goes on.
"""

from __future__ import annotations

import ctypes
import errno
import os


def apply_realtime_priority(priority: int, warn, tasks=None, set_scheduler=None) -> bool:
    """Put every thread of this process under SCHED_FIFO at ``priority`` (1-99; 0: leave
    the normal scheduler); whether it took. The threads are DDS's receive and event
    threads as well as Python's (threads started later inherit it from theirs). At 1 kHz
    on two shared cores, the loop's processes otherwise wait behind the bookkeeping and
    whatever else runs: several times more deadlines are missed at the normal scheduler
    than at FIFO 50 (docs/perf/ros_graph_2026-12.md).
    A refusal (no CAP_SYS_NICE, no rtprio limit) or a system without SCHED_FIFO is one
    ``warn(line)`` and the normal scheduler: the run goes on. ``tasks`` (thread ids, default
    /proc/self/task) and ``set_scheduler`` (default os.sched_setscheduler) for tests."""
    if priority <= 0:
        return False
    setter = set_scheduler or getattr(os, "sched_setscheduler", None)
    policy = getattr(os, "SCHED_FIFO", None)
    if setter is None or policy is None:
        warn(f"realtime_priority {priority} not applied: this system has no SCHED_FIFO; "
             "running at the normal scheduler")
        return False
    if tasks is None:
        tasks = [int(t) for t in os.listdir("/proc/self/task")]
    try:
        for tid in tasks:
            try:
                setter(tid, policy, os.sched_param(priority))
            except ProcessLookupError:  # a thread that ended since the listing
                continue
    except OSError as err:
        warn(f"realtime_priority {priority} not applied ({err.strerror}): running at the "
             "normal scheduler; SCHED_FIFO needs CAP_SYS_NICE or an rtprio limit "
             "(limits.conf)")
        return False
    return True


class _SchedAttr(ctypes.Structure):
    """struct sched_attr of sched_setattr(2), its first version (48 bytes)."""

    _fields_ = [("size", ctypes.c_uint32), ("sched_policy", ctypes.c_uint32),
                ("sched_flags", ctypes.c_uint64), ("sched_nice", ctypes.c_int32),
                ("sched_priority", ctypes.c_uint32), ("sched_runtime", ctypes.c_uint64),
                ("sched_deadline", ctypes.c_uint64), ("sched_period", ctypes.c_uint64)]


#: sched_setattr's system call number by machine (glibc has no wrapper for it).
_SYS_SCHED_SETATTR = {"x86_64": 314, "aarch64": 274}


def set_fair_slice(tid: int, slice_ns: int):
    """Thread ``tid`` under SCHED_OTHER with the slice ``slice_ns`` and its nice value as
    it was (sched_setattr sets both); OSError on a refusal."""
    number = _SYS_SCHED_SETATTR.get(os.uname().machine)
    if number is None or not hasattr(os, "SCHED_OTHER"):
        raise OSError(errno.ENOSYS, f"no sched_setattr for {os.uname().machine}")
    attr = _SchedAttr(ctypes.sizeof(_SchedAttr), os.SCHED_OTHER, 0,
                      os.getpriority(os.PRIO_PROCESS, tid), 0, slice_ns, 0, 0)
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.syscall(number, tid, ctypes.byref(attr), 0) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code))


def apply_sched_slice(slice_us: int, warn, tasks=None, set_slice=None) -> bool:
    """Ask for ``slice_us`` us slices (0: leave the kernel's) for every thread of this
    process under the normal scheduler; whether it took. EEVDF (Linux 6.12+) lets a
    woken thread with a shorter slice take the core from a running one with a longer
    slice at once. In lockstep the simulator publishes its bookkeeping (batch, views,
    markers) right after the state, and the controller was often woken on that same core
    (the kernel packs tasks onto few vCPUs here): it waited ~130 us instead of ~55 for
    the state (docs/perf/ros_graph_2026-12.md). A refusal or an older system is
    one ``warn(line)`` and the default slice: the run goes on. ``tasks`` (thread ids,
    default /proc/self/task) and ``set_slice(tid, ns)`` (default set_fair_slice) for
    tests."""
    if slice_us <= 0:
        return False
    setter = set_slice or set_fair_slice
    if tasks is None:
        tasks = [int(t) for t in os.listdir("/proc/self/task")]
    try:
        for tid in tasks:
            try:
                setter(tid, slice_us * 1000)
            except ProcessLookupError:  # a thread that ended since the listing
                continue
    except OSError as err:
        warn(f"sched_slice_us {slice_us} not applied ({err.strerror}): running with the "
             "kernel's default slice (custom slices need Linux 6.12 or newer)")
        return False
    return True
