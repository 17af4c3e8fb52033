"""The rclpy workarounds of ``uvg_ros.ros.compat`` hold for the installed rclpy: it is the
release they were written for (a newer one fails here until each is checked again), and
every private name they use is still there."""

from __future__ import annotations

from uvg_ros.ros import rosenv

rosenv.prepare_current_process()

from rclpy.node import Node  # noqa: E402 (after the ROS environment)
from rclpy.subscription import Subscription  # noqa: E402

from uvg_ros.ros import compat  # noqa: E402


def test_the_installed_rclpy_is_the_release_the_workarounds_target():
    assert compat.installed_rclpy() == compat.RCLPY_TARGET, (
        f"rclpy {compat.installed_rclpy()} is installed, the workarounds in "
        f"uvg_ros/ros/compat.py target {compat.RCLPY_TARGET}: check each one, then "
        "update RCLPY_TARGET")


def test_the_private_names_the_workarounds_use_exist():
    assert issubclass(compat.RCLError, Exception)
    assert hasattr(Subscription.CallbackType, "WithMessageInfo")
    assert "_parameter_overrides" in Node.__init__.__code__.co_names


def test_a_callback_with_info_takes_the_pair_or_two_arguments():
    import rclpy
    from std_msgs.msg import String

    context = rclpy.Context()
    rclpy.init(context=context)  # the test's domain (conftest.py)
    try:
        node = Node("compat_probe", context=context,
                    enable_rosout=False, start_parameter_services=False)
        got = []
        sub = node.create_subscription(String, "/compat_probe",
                                       lambda m, i: got.append((m, i)), 1)
        compat.info_callbacks_as_pairs(node)
        compat.info_callbacks_as_pairs(node)  # once is enough: not wrapped twice
        sub.callback(("message", "info"))          # EventsExecutor 9.1: one pair
        sub.callback("message", "info")            # the others: two arguments
        assert got == [("message", "info"), ("message", "info")]
        assert compat.take_message(sub) is None    # nothing queued
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
