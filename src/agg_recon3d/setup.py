from setuptools import find_packages, setup

package_name = "agg_recon3d"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "matplotlib", "numpy", "open3d", "opencv-python-headless", "pycolmap", "scikit-image",
                      "scipy", "tqdm"],
    zip_safe=False,
    maintainer="agg maintainers",
    maintainer_email="agg@example.invalid",
    description="Three-view volumetric reconstruction, multi-view SfM.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "three_view = agg_recon3d.ros.three_view_node:main",
            "multiview_reconstruction = agg_recon3d.ros.multiview_node:main",
        ],
        "agg.verbs": [
            "library = agg_recon3d.cli.library",
            "study = agg_recon3d.cli.study",
        ],
    },
)
