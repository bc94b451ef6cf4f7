"""efw_ros: elastic flapping wing structural dynamics for ROS 2 (ament_python).

rclpy and the message packages are not listed in install_requires: on a ROS 2 installation they
come from the distribution; on these machines from requirements-ros.txt (the PyPI Jazzy wheels).
"""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "efw_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
    ],
    install_requires=["setuptools", "numpy", "scipy", "PyYAML", "matplotlib", "rosbags"],
    zip_safe=True,
    maintainer="efw_ros maintainers",
    maintainer_email="maintainers@users.noreply.efwros.example",
    description="Closed-form structural dynamics of an elastic flapping wing driven by a servo.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "efw = efw_ros.cli.main:main",
            "servo_node = efw_ros.ros.servo_node:main",
            "wing_node = efw_ros.ros.wing_node:main",
            "command_player = efw_ros.ros.command_player:main",
        ],
    },
)
