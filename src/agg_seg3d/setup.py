from setuptools import find_packages, setup

package_name = "agg_seg3d"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={package_name: ["weights/*.pt"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "numpy", "open3d", "scipy", "torch"],
    zip_safe=False,
    maintainer="agg maintainers",
    maintainer_email="agg@example.invalid",
    description="3D instance segmentation of stockpile clouds.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "stockpile_seg3d = agg_seg3d.ros.stockpile_seg3d_node:main",
            "cloud_merge = agg_seg3d.ros.cloud_merge_node:main",
        ],
        "agg.train": [
            "seg3d = agg_seg3d.cli.train_seg3d",
        ],
    },
)
