from setuptools import find_packages, setup

package_name = "ephem_analysis"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    # The viewer's page (no external assets), found next to view_server.py.
    package_data={package_name: ["static/*.html", "static/*.js", "static/*.css"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ephem maintainers",
    maintainer_email="maintainers@ephem.example.com",
    description="Recording and analysis of ephem runs: the rosbag2 recorder node, bag reading, metrics, plots and reports.",
    license="Apache-2.0",
    entry_points={
        # Register only entry points whose module exists: colcon installs a
        # script for each, and a missing module fails at run time, not here.
        "console_scripts": [
            "record = ephem_analysis.record_main:entry_point",
            "analyze = ephem_analysis.analyze_main:entry_point",
            "view = ephem_analysis.view_main:entry_point",
        ],
    },
)
