"""Packaging of slidercrank_bag (ament_python layout, also installable with plain pip)."""

from setuptools import find_packages, setup

package_name = "slidercrank_bag"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=True,
    description=(
        "rosbag2-compatible MCAP bags of the slider-crank graph: writer, recorder, "
        "replay, recovery, reader."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "slidercrank-record = slidercrank_bag.recorder_node:main",
            "slidercrank-replay = slidercrank_bag.replay_node:main",
            "slidercrank-bag-recover = slidercrank_bag.recover:main",
            "slidercrank-live = slidercrank_bag.live_node:main",
        ],
    },
)
