from setuptools import find_packages, setup

package_name = "agg_eval"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "matplotlib", "numpy", "open3d", "opencv-python-headless", "scipy", "tqdm"],
    zip_safe=False,
    maintainer="agg maintainers",
    maintainer_email="agg@example.invalid",
    description="Evaluations of every stage against the ground truth stored with the data.",
    license="Apache-2.0",
    entry_points={
        "agg.eval": [
            "three-view = agg_eval.cli.three_view",
            "recon = agg_eval.cli.recon",
            "particles = agg_eval.cli.particles",
            "completion = agg_eval.cli.completion",
            "stockpile = agg_eval.cli.stockpile",
            "seg3d = agg_eval.cli.seg3d",
            "seg2d = agg_eval.cli.seg2d",
            "volume = agg_eval.cli.volume",
        ],
    },
)
