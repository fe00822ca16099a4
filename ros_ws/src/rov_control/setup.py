"""ament_python package rov_control; builds with colcon and installs editable with pip."""

from setuptools import find_packages, setup

package_name = "rov_control"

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
    description="Disturbance observer, Lyapunov surge control, sliding mode, adaptive CBF filter",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "disturbance_observer = rov_control.disturbance_observer_node:main",
            "nominal_controller = rov_control.nominal_controller_node:main",
            "cbf_safety_filter = rov_control.cbf_safety_filter_node:main",
            "reference_source = rov_control.reference_source_node:main",
        ],
    },
)
