from setuptools import find_packages, setup

package_name = "agg_tools"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="agg maintainers",
    maintainer_email="agg@example.invalid",
    description="The agg CLI, bag I/O, launcher, interface builder and replay-test harness.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "agg = agg_tools.cli.main:main",
        ],
    },
)
