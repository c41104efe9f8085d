from setuptools import find_packages, setup

package_name = "agg_core"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={package_name: ["data/specs/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=[
        "setuptools", "fpsample", "laspy", "lazrs", "matplotlib", "numpy", "open3d",
        "opencv-python-headless", "pycocotools", "pye57", "PyYAML", "scipy", "torch", "tqdm"
    ],
    zip_safe=False,
    maintainer="agg maintainers",
    maintainer_email="agg@example.invalid",
    description="The pure core shared by the packages: morphology, gradation, instance metrics, units, sync.",
    license="Apache-2.0",
)
