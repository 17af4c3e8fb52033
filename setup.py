"""ament_python / setuptools build for uvg_ros.

The same console scripts serve `ros2 run uvg_ros <node>` on a full ROS 2 install
(setup.cfg puts them under lib/uvg_ros for colcon) and plain PATH use in the venv.
"""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "uvg_ros"

NODES = [
    "biped_sim",
    "uvg_controller",
    "nmpc_controller",
    "cot_monitor",
    "recorder",
    "state_estimator",
    "live_view",  # Foxglove WebSocket server of a run (uvg-ros run --live)
    "control_loop",  # biped_sim + the controller in one process (uvg-ros run --compose)
    "mode_manager",  # UVG at commanded speeds (uvg-ros run --command)
    "walk_commander",  # plays a command schedule on /walk_command
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "benchmarks"]),
    # The compiled simulator's C driver, compiled at run time with the generated model.
    # Fast DDS defaults for runs (rosenv.ros_environment).
    package_data={f"{PACKAGE}.sim": ["hybrid_dop853.c"],
                  f"{PACKAGE}.ros": ["fastdds_profile.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.json")),
        (f"share/{PACKAGE}/config/foxglove", glob("config/foxglove/*.json")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    # Every third-party module uvg_ros imports, by PyPI name (test/test_dependencies.py
    # checks); the exact versions are pinned in the lock requirements.txt. ROS 2 packages
    # (rclpy, the message packages) are package.xml's: on a ROS install they are not pip's.
    install_requires=[
        "casadi",
        "distributed",
        "foxglove-sdk",
        "matplotlib",
        "mcap",
        "mcap-ros2-support",
        "numpy",
        "pyyaml",
        "rich",
        "scipy",
    ],
    zip_safe=True,
    maintainer="uvg_ros developers",
    description="UVG control of a planar kneed biped, benchmarked against TOPT + NMPC",
    license="Apache-2.0",
    entry_points={
        "console_scripts": ["uvg-ros = uvg_ros.cli.main:main"]
        + [f"{node} = uvg_ros.ros.nodes.{node}:main" for node in NODES],
    },
)
