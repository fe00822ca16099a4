"""ament_python package rov_msgs_py; builds with colcon and installs editable with pip."""

from setuptools import find_packages, setup

package_name = "rov_msgs_py"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    tests_require=["pytest"],
    zip_safe=True,
    maintainer="ROV adaptive-CBF maintainers",
    maintainer_email="rov-cbf@example.org",
    description="Interface contract of the ROV graph: topics, QoS, frames, conversions, MCAP",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder = rov_msgs_py.recorder_node:main",
            "recover_bag = rov_msgs_py.recover_bag:main",
        ],
    },
)
