"""Packaging of slidercrank_bringup (ament_python layout, also installable with plain pip)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "slidercrank_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml") + glob("config/*.json")),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    description="Graph runner, graph file, main job and conformance suite of slidercrank.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "slidercrank-run = slidercrank_bringup.runner:main",
            "slidercrank-selfcheck = slidercrank_bringup.selfcheck:main",
            "slidercrank-conformance = slidercrank_bringup.conformance:main",
        ],
    },
)
