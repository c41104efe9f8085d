from setuptools import find_packages, setup

package_name = "agg_complete"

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
    description="3D shape completion, shape percentage, 3D morphology, reports.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "pile_volume = agg_complete.ros.pile_volume_node:main",
            "shape_completion = agg_complete.ros.shape_completion_node:main",
        ],
        "agg.train": [
            "completion = agg_complete.cli.train_completion",
        ],
    },
)
