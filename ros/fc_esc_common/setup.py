"""colcon's build of the packages the nodes share (ament_python): each is a
link to the one at the repository root, which the pip build installs too."""

from setuptools import setup

setup(
    name="fc_esc_common", version="0.1.0",
    packages=["fc_native", "fc_digout", "fc_ros", "fc_tunables", "fc_bag", "fc_harness"],
    package_data={"fc_harness": ["*.xml"]},
    data_files=[("share/ament_index/resource_index/packages", ["resource/fc_esc_common"]),
                ("share/fc_esc_common", ["package.xml"])],
)
