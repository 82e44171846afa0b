"""colcon's build of this ROS package (ament_python): the Python package
beside this file is a link to the one at the repository root, which the
pip build (pyproject.toml) installs as well."""

from setuptools import setup

PACKAGE = "fc_foxglove"

setup(
    name=PACKAGE, version="0.1.0", packages=[PACKAGE],
    package_data={PACKAGE: ["layout.json"]},
    data_files=[("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
                (f"share/{PACKAGE}", ["package.xml"])],
    entry_points={"console_scripts": [f"{PACKAGE} = {PACKAGE}.node:main"]},
)
