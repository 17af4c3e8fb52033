"""Run-time environment for ROS 2 from the PyPI wheels (no rclpy import here).

The Kilted wheels install into the venv prefix (``.venv/lib``, ``.venv/share``) and
ship no RPATH. What they need at run time:

- ``LD_LIBRARY_PATH`` with ``<prefix>/lib`` and ``site-packages/ros_*.libs``. The
  wheel ``ros-wheels-bootstrapper`` handles this for every ``.venv/bin/python``: its
  ``.pth`` file re-executes the interpreter once at start-up with those directories
  added and sets ``_ROS_WHEELS_BOOTSTRAP_COMPLETE=1``. Our own messages
  (``uvg_ros_msgs``, installed by setup.sh into ``<prefix>/lib``) ride on the same
  path, so nothing has to be done in-process. The dynamic linker reads the variable
  only at start-up, so it cannot be set from inside a running process; it is added
  here for subprocesses so that they work even when started with the guard set.
- ``AMENT_PREFIX_PATH``: the ament index (``ament_index_python``, package share
  directories) raises without it; rclpy itself starts without it. Set to the prefix
  when unset. On a sourced ROS 2 install it is already set and left alone.
- ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (subprocesses only, default): a run of
  several nodes on this machine stays on loopback unless the caller says otherwise.
- ``FASTDDS_DEFAULT_PROFILES_FILE``: ``fastdds_profile.xml`` beside this module
  (reliable writers' heartbeat every 100 ms instead of 3 s: acknowledgements and
  repairs come that much sooner) unless the caller names a profile file of their own.
- ``ROS_DOMAIN_ID``: given explicitly (see :func:`free_domain_id`, held through a
  machine-wide lock file per ID) so that parallel runs and tests do not hear each other.

``python -m uvg_ros.ros.rosenv`` prints ``export`` lines for a shell.
"""

from __future__ import annotations

import fcntl
import os
import random
import re
import shlex
import sys
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path

#: Domain IDs handed out by :func:`free_domain_id`. 0 (everyone's default) is left
#: out; on Linux, Fast DDS's port mapping stays clear of ephemeral ports up to 101.
DOMAIN_ID_RANGE = range(1, 102)

_held_domain_locks: dict[int, int] = {}

#: Fast DDS defaults for every process of a run (see the module docstring).
FASTDDS_PROFILE = Path(__file__).with_name("fastdds_profile.xml")
_PROFILE_VARIABLES = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")


def _set_profile(env) -> None:
    """Our Fast DDS profile file, unless ``env`` names one already."""
    if not any(env.get(k) for k in _PROFILE_VARIABLES):
        env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(FASTDDS_PROFILE)


def ros_prefix() -> Path | None:
    """The prefix of the ROS 2 wheels, i.e. this interpreter's venv, or None if absent."""
    prefix = Path(sys.prefix)
    if (prefix / "share" / "ament_index" / "resource_index").is_dir():
        return prefix
    return None


def _library_dirs(prefix: Path) -> list[str]:
    """Directories the wheels' shared libraries (and ours) are loaded from."""
    site = prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    libs = sorted(str(p) for p in (site / "site-packages").glob("ros_*.libs") if p.is_dir())
    return [str(prefix / "lib"), *libs]


def _prepend_path(value: str | None, dirs: list[str]) -> str:
    parts = [p for p in (value or "").split(os.pathsep) if p]
    return os.pathsep.join([d for d in dirs if d not in parts] + parts)


def ros_environment(
    base: Mapping[str, str] | None = None, *, domain_id: int | None = None
) -> dict[str, str]:
    """Environment for spawning ROS 2 node subprocesses.

    ``base`` (default ``os.environ``) is copied, never modified. Variables already set
    in it win, except that the wheels' library directories are prepended to
    ``LD_LIBRARY_PATH`` when missing, and ``domain_id``, when given, sets
    ``ROS_DOMAIN_ID``.
    """
    env = dict(os.environ if base is None else base)
    prefix = ros_prefix()
    if prefix is not None:
        if not env.get("AMENT_PREFIX_PATH"):
            env["AMENT_PREFIX_PATH"] = str(prefix)
        env["LD_LIBRARY_PATH"] = _prepend_path(env.get("LD_LIBRARY_PATH"), _library_dirs(prefix))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    _set_profile(env)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(int(domain_id))
    return env


def prepare_current_process() -> None:
    """Set in ``os.environ`` what can still take effect here; call before importing rclpy.

    ``AMENT_PREFIX_PATH`` and the Fast DDS profile file (each when unset). The library
    path is the bootstrapper's job (see the module docstring); discovery range and
    domain are left to the user.
    """
    prefix = ros_prefix()
    if prefix is not None and not os.environ.get("AMENT_PREFIX_PATH"):
        os.environ["AMENT_PREFIX_PATH"] = str(prefix)
    _set_profile(os.environ)


def _lock_dir() -> Path:
    lock_dir = Path(tempfile.gettempdir()) / "uvg_ros_domain_ids"
    lock_dir.mkdir(exist_ok=True)
    return lock_dir


def domain_lock_file(domain: int) -> Path:
    """The machine-wide lock file of ``domain`` (held with ``flock`` while in use)."""
    return _lock_dir() / f"{int(domain)}.lock"


def claim_domain_id(domain: int) -> bool:
    """Hold ``domain`` like :func:`free_domain_id` does; False if another process holds it."""
    if domain in _held_domain_locks:
        return True
    fd = os.open(domain_lock_file(domain), os.O_CREAT | os.O_RDWR, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return False
    _held_domain_locks[domain] = fd
    return True


def free_domain_id(exclude=()) -> int:
    """A ROS_DOMAIN_ID no other process on this machine holds through this function.

    Each ID is held by an exclusive ``flock`` on a file in the temp directory until
    :func:`release_domain_id` or the end of this process, so concurrent test runs on
    one machine get different domains. ``exclude``: IDs not to hand out. Raises
    RuntimeError when the range is taken.
    """
    candidates = [d for d in DOMAIN_ID_RANGE if d not in _held_domain_locks and d not in exclude]
    random.shuffle(candidates)
    for domain in candidates:
        if claim_domain_id(domain):
            return domain
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {DOMAIN_ID_RANGE}")


#: The RTPS port mapping (DDS-RTPS spec 9.6.1.1, every vendor's default): a
#: participant in domain d binds UDP ports from PB + DG * d, the discovery multicast
#: port first, then two unicast ports per participant from +10 on (measured here: one
#: rclpy node in domain 57 with LOCALHOST discovery bound 21660 and 21661).
RTPS_PORT_BASE, RTPS_DOMAIN_GAIN = 7400, 250
_UDP_TABLES = ("/proc/net/udp", "/proc/net/udp6")


def domain_ports_in_use(domain: int) -> list[int] | None:
    """UDP ports of ``domain``'s RTPS range that a process on this machine has bound
    (any DDS participant in that domain, whatever its discovery range), from the
    kernel's socket tables: instant, where a DDS discovery probe waits seconds for an
    answer. None where the tables cannot be read (not Linux)."""
    low = RTPS_PORT_BASE + RTPS_DOMAIN_GAIN * int(domain)
    found: set[int] = set()
    read = False
    for table in _UDP_TABLES:
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        read = True
        for line in lines:
            fields = line.split()
            if len(fields) > 1 and ":" in fields[1]:
                port = int(fields[1].rsplit(":", 1)[1], 16)
                if low <= port < low + RTPS_DOMAIN_GAIN:
                    found.add(port)
    return sorted(found) if read else None


def release_domain_id(domain: int) -> None:
    """Give back an ID from :func:`free_domain_id` (no-op if this process does not hold it)."""
    fd = _held_domain_locks.pop(domain, None)
    if fd is not None:
        os.close(fd)


#: Where Fast DDS keeps its shared-memory transport's files (boost.interprocess, Linux).
SHM_DIR = Path("/dev/shm")
#: A participant's segment ``fastdds_<16 hex>`` and its lock file (``_el``).
_SEGMENT_LOCK = re.compile(r"fastdds_[0-9a-f]{16}_el")


def remove_dead_shm_segments(directory: Path = SHM_DIR, min_age_s: float = 1.0) -> int:
    """Delete the shared-memory segments of Fast DDS participants that are gone; returns
    how many.

    A participant holds an flock on its segment's ``_el`` file while it lives. The
    launcher ends without its listener's DDS teardown, and so does a node whose teardown
    hangs or that is killed (``teardown.end_process``: rclpy's destroy can deadlock in
    Fast DDS), so their segments stay in /dev/shm, RAM, ~0.5 MB each: 2 per ``uvg-ros
    run`` measured, 1761 files and 267 MB after a few hours of this project's tests and
    runs. A lock file nobody holds marks a dead segment
    (``fastdds shm clean`` uses the same test, and removes every such file); one younger
    than ``min_age_s`` is left alone, as its participant may be between creating and
    locking it. Files of other names (the shared ports, other programs') are not
    touched."""
    removed = 0
    try:
        names = os.listdir(directory)
    except OSError:
        return 0
    now = time.time()
    for name in names:
        if not _SEGMENT_LOCK.fullmatch(name):
            continue
        lock = directory / name
        try:
            if now - lock.stat().st_mtime < min_age_s:
                continue
            fd = os.open(lock, os.O_RDONLY)
        except OSError:
            continue  # gone meanwhile (another cleaner), or not ours to open
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            continue  # held: its participant lives
        else:
            for path in (directory / name[: -len("_el")], lock):
                try:
                    path.unlink()
                except OSError:
                    pass
            removed += 1
        finally:
            os.close(fd)
    return removed


#: What :func:`ros_environment` may add or change (``ROS_DOMAIN_ID`` only on request).
MANAGED_VARIABLES = ("AMENT_PREFIX_PATH", "LD_LIBRARY_PATH", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                     "FASTDDS_DEFAULT_PROFILES_FILE")


def main() -> None:
    """Print ``export`` lines for :data:`MANAGED_VARIABLES`, for a shell to ``eval``."""
    env = ros_environment()
    for key in MANAGED_VARIABLES:
        if key in env:
            print(f"export {key}={shlex.quote(env[key])}")


if __name__ == "__main__":
    main()
