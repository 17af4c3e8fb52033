"""Every use of rclpy beyond its documented API, in one place, each with the rclpy release
it was written for (``RCLPY_TARGET``: the ROS 2 Kilted wheels of the lock).
test/test_compat.py fails when the installed rclpy is another release, so that each
workaround here is looked at again (still needed? still working?) before it is trusted.

* :func:`take_message`: a subscription's queued message taken now, through its C handle
  (``Subscription.handle.take_message``), ahead of the executor. No public call takes
  one message outside an executor.
* :func:`info_callbacks_as_pairs`: rclpy 9.1's EventsExecutor calls a callback that
  takes message info with one argument, the (message, info) pair, where the other
  executors pass two; the subscription's private ``_callback`` is wrapped (its setter
  would re-derive the callback type). rclpy's later releases fixed the executor.
* :func:`parameter_override`: the value a parameter file or ``-p`` gave a parameter
  (``Node._parameter_overrides``), to word the error of a declaration rclpy refused.
* :data:`RCLError`: the exception of rclpy's C extension (``rclpy.init`` with a bad
  argument raises it), from ``rclpy.impl.implementation_singleton``.
"""

from __future__ import annotations

from importlib.metadata import version

from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.subscription import Subscription

#: The rclpy release (major.minor) these workarounds target.
RCLPY_TARGET = "9.1"

RCLError = rclpy_implementation.RCLError


def installed_rclpy() -> str:
    """The installed rclpy's release, major.minor."""
    return ".".join(version("rclpy").split(".")[:2])


def take_message(subscription):
    """The next (message, info) waiting in ``subscription``'s reader, None if none."""
    with subscription.handle:
        return subscription.handle.take_message(subscription.msg_type, subscription.raw)


def parameter_override(node, name: str):
    """The override ``node`` was given for parameter ``name`` (a Parameter), or None."""
    return getattr(node, "_parameter_overrides", {}).get(name)


def info_callbacks_as_pairs(node):
    """Let ``node``'s subscriptions with message info run on rclpy 9.1's EventsExecutor
    (see the module docstring). Call it for subscriptions that exist when the node is
    added to the executor (every node here creates those in its constructor)."""
    for sub in node.subscriptions:
        if sub._callback_type is not Subscription.CallbackType.WithMessageInfo or \
                getattr(sub._callback, "takes_pair", False):
            continue
        callback = sub._callback

        def on_pair(pair, info=None, _callback=callback):
            return _callback(*pair) if info is None else _callback(pair, info)

        on_pair.takes_pair = True  # type: ignore[attr-defined]
        sub._callback = on_pair  # the setter would re-derive the callback type
