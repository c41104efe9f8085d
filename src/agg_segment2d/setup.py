from setuptools import find_packages, setup

package_name = "agg_segment2d"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={package_name: ["weights/*.pt"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=[
        "setuptools", "numpy", "onnx", "onnxruntime", "opencv-python-headless", "ruptures", "scikit-image",
        "scipy", "torch", "torchvision"
    ],
    zip_safe=False,
    maintainer="agg maintainers",
    maintainer_email="agg@example.invalid",
    description="Image segmentation, 2D morphology, gradation.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "stockpile_2d = agg_segment2d.ros.stockpile_2d_node:main",
        ],
        "agg.train": [
            "seg2d = agg_segment2d.cli.train_seg2d",
        ],
    },
)
