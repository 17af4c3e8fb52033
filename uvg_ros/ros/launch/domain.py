"""The run's DDS domain: a free one, or the one asked for, refused when in use."""

from __future__ import annotations

from uvg_ros.errors import UvgError
from uvg_ros.ros import rosenv

#: Discovery probe of a domain with ports bound, s: a node already there may answer
#: the probe's first announcements or only with its periodic one, every 3 s in Fast DDS
#: (measured here: found after 0.2-3.1 s). The probe returns at the first node it finds.
#: On the usual path (a free domain, no ports bound) no probe runs: it cost every run
#: these 4 s.
PROBE_S = 4.0
#: Valid ROS_DOMAIN_IDs (the DDS port mapping of ROS 2 on Linux).
DOMAIN_IDS = range(0, 233)


def claim_domain(asked: int | None) -> int:
    """The run's domain, held (``rosenv.claim_domain_id``) until ``release_domain_id``:
    ``asked`` if it is free, else UvgError; None: a free domain without nodes in it."""
    from uvg_ros.ros.nodes.run_listener import domain_nodes  # rclpy only for a run

    if asked is not None:
        if asked not in DOMAIN_IDS:
            raise UvgError(f"--domain {asked}: a ROS_DOMAIN_ID is in "
                           f"{DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1}")
        if not rosenv.claim_domain_id(asked):
            raise UvgError(f"--domain {asked}: in use by another uvg-ros run or test on "
                           f"this machine (lock {rosenv.domain_lock_file(asked)})")
        nodes = domain_nodes(asked, PROBE_S) if rosenv.domain_ports_in_use(asked) != [] \
            else []
        if nodes:
            rosenv.release_domain_id(asked)
            raise UvgError(f"--domain {asked}: in use, ROS nodes found on it: "
                           f"{', '.join(nodes)}")
        return asked
    skipped: list[int] = []
    while True:
        try:
            domain = rosenv.free_domain_id(exclude=skipped)
        except RuntimeError as err:
            raise UvgError(str(err)) from None
        ports = rosenv.domain_ports_in_use(domain)
        if ports == [] or (ports is None and not domain_nodes(domain, PROBE_S)):
            return domain
        rosenv.release_domain_id(domain)
        skipped.append(domain)
