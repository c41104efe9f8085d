from setuptools import find_packages, setup

package_name = "agg_capture"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "mujoco", "numpy", "open3d", "opencv-python-headless", "pycocotools", "scipy", "tqdm"],
    zip_safe=False,
    maintainer="agg maintainers",
    maintainer_email="agg@example.invalid",
    description="Sensors: bag replay and recording nodes, the simulated aggregate world.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bag_player = agg_capture.ros.bag_player_node:main",
            "bag_recorder = agg_capture.ros.bag_recorder_node:main",
            "sim_rig = agg_capture.ros.sim_rig_node:main",
        ],
        "agg.verbs": [
            "sim = agg_capture.cli.sim",
        ],
    },
)
