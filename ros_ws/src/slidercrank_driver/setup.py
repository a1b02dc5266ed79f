"""Packaging of slidercrank_driver (ament_python layout, also installable with plain pip)."""

from setuptools import find_packages, setup

package_name = "slidercrank_driver"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description="The driver kit: a device behind the plant contract (docs/rig-driver.md).",
    license="Apache-2.0",
)
