from setuptools import find_packages, setup

package_name = "agg_core"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    package_data={"agg_core": ["data/*.xml", "interfaces/templates/*"]},
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="agg maintainers",
    maintainer_email="agg@example.invalid",
    description="Pure code shared by the graph: conversions, units, morphology, bag I/O, the agg CLI.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "agg = agg_core.cli.main:main",
        ],
    },
)
