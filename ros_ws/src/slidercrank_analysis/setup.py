"""Packaging of slidercrank_analysis (ament_python layout, also installable with plain pip)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "slidercrank_analysis"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config/studies", glob("config/studies/*.yaml")),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    description=(
        "The one offline closed loop (lockstep mirror), figures of merit, paper figures "
        "run report and Dask studies of the slider-crank."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "slidercrank-study = slidercrank_analysis.study.cli:main",
        ],
    },
)
