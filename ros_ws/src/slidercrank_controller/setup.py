"""Packaging of slidercrank_controller (ament_python layout, also installable with plain pip)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "slidercrank_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    description="Act-and-wait (bang-bang) controller of the slider-crank with its two loops.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "slidercrank-controller = slidercrank_controller.controller_node:main",
        ],
    },
)
