"""colcon's build of this ROS package (ament_python): the Python package
beside this file is a link to the one at the repository root, which the
pip build (pyproject.toml) installs as well."""

from glob import glob

from setuptools import setup

PACKAGE = "fc_sim_node"

setup(
    name=PACKAGE, version="0.1.0", packages=[PACKAGE],
    package_data={PACKAGE: ["maps/*.yaml"]},
    data_files=[("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
                (f"share/{PACKAGE}", ["package.xml"]),
                (f"share/{PACKAGE}/maps", sorted(glob(f"{PACKAGE}/maps/*.yaml")))],
    entry_points={"console_scripts": [f"{PACKAGE} = {PACKAGE}.node:main"]},
)
