"""Packaging of slidercrank_interface (ament_python layout, also installable with plain pip)."""

from setuptools import find_packages, setup

package_name = "slidercrank_interface"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={
        package_name: [
            "fastdds_profiles.xml",
            "fastdds_recorder_profiles.xml",
            "fastdds_plant_realtime_profiles.xml",
        ]
    },
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    description=(
        "The slider-crank contract in code: names, QoS, Sample and its codec, "
        "actuator-guard semantics, node main and spin loop, parameter tables."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [],
    },
)
