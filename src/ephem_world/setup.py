from setuptools import find_packages, setup

package_name = "ephem_world"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ephem maintainers",
    maintainer_email="maintainers@ephem.example.com",
    description="The arena of ephem: zones, targets, kinematics, sensing, pick/drop and deliveries; the world node and its RViz markers.",
    license="Apache-2.0",
    entry_points={
        # Register only entry points whose module exists: colcon installs a
        # script for each, and a missing module fails at run time, not here.
        "console_scripts": [
            "world = ephem_world.world_main:entry_point",
        ],
    },
)
