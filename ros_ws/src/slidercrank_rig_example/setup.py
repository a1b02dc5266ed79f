"""Packaging of slidercrank_rig_example (ament_python layout, also installable with plain pip)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "slidercrank_rig_example"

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
    zip_safe=True,
    description=(
        "A reference rig driver on the driver kit behind a device on UDP (CiA 402 state "
        "machine), and the example device process."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "slidercrank-rig-device = slidercrank_rig_example.device:main",
            "slidercrank-rig-driver = slidercrank_rig_example.driver:main",
        ],
    },
)
