"""ament_python package rov_bringup; builds with colcon and installs editable with pip."""

from setuptools import find_packages, setup

package_name = "rov_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ROV adaptive-CBF maintainers",
    maintainer_email="rov-cbf@example.org",
    description="Scenarios, graph launcher, in-process loop, bag series, metrics and figures",
    license="Apache-2.0",
    tests_require=["pytest"],
)
