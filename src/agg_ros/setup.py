from setuptools import find_packages, setup

package_name = "agg_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    package_data={"agg_ros": ["data/*.xml"]},
    install_requires=["setuptools", "numpy", "opencv-python-headless", "scipy"],
    zip_safe=False,
    maintainer="agg maintainers",
    maintainer_email="agg@example.invalid",
    description="The ROS layer of the nodes: message conversions, QoS, diagnostics, parameters, node runner.",
    license="Apache-2.0",
)
