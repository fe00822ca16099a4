"""ament_python package rov_sim; builds with colcon and installs editable with pip."""

from setuptools import find_packages, setup

package_name = "rov_sim"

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
    description="6-DOF Fossen ROV plant, JONSWAP waves, current, MoorDyn tether, jet, sensors",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "simulator = rov_sim.simulator_node:main",
            "sensors = rov_sim.sensors_node:main",
        ],
    },
)
