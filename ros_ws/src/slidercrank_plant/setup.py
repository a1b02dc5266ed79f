"""Packaging of slidercrank_plant (ament_python layout, also installable with plain pip)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "slidercrank_plant"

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
    description="The 1 kHz plant node that emulates the slider-crank rig's actuator hardware.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "slidercrank-plant = slidercrank_plant.plant_node:main",
        ],
    },
)
