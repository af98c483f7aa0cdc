from glob import glob

from setuptools import find_packages, setup

package_name = "ephem_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # The study's YAML files: config/ here is a symlink to the workspace's
        # config/, installed to share/ephem_bringup/config so that an installed
        # ephem finds them with ament_index_python.get_package_share_directory.
        ("share/" + package_name + "/config", sorted(glob("config/*.yaml"))),
        # ros2 launch ephem_bringup swarm.launch.py config:=demo out:=BAG
        ("share/" + package_name + "/launch", sorted(glob("launch/*.launch.py"))),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ephem maintainers",
    maintainer_email="maintainers@ephem.example.com",
    description="The orchestration of ephem: the in-process engine, the swarm launcher and the sweep runner.",
    license="Apache-2.0",
    entry_points={
        # Register only entry points whose module exists: colcon installs a
        # script for each, and a missing module fails at run time, not here.
        "console_scripts": [
            "swarm = ephem_bringup.swarm:entry_point",
            "sweep = ephem_bringup.sweep.cli:entry_point",
        ],
    },
)
