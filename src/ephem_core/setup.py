from setuptools import find_packages, setup

package_name = "ephem_core"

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
    description="The typed contracts of ephem: errors, domain vocabulary, message dataclasses, arena, seeding, topics, the config model, and the ROS helpers.",
    license="Apache-2.0",
)
