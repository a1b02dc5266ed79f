"""Packaging of slidercrank_model (ament_python layout, also installable with plain pip)."""

from setuptools import Extension, find_packages, setup

# The compiled plant step (integrator.make_stepper). Bit-for-bit equal to the Python reference
# only without contraction into fused multiply-adds and without -ffast-math.
fastcore = Extension(
    "slidercrank_model._fastcore",
    sources=["slidercrank_model/_fastcore.c"],
    extra_compile_args=["-ffp-contract=off", "-fno-fast-math"],
    libraries=["m"],
)

package_name = "slidercrank_model"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    ext_modules=[fastcore],
    install_requires=["setuptools"],
    extras_require={"test": ["pytest"]},
    zip_safe=False,
    description=(
        "Physics model of the slider-crank without rclpy (Beckers et al., Eq. 2 / "
        "Appendix A, Table 1): kinematics, dynamics, rod load, integrator, imperfection "
        "model, plant core."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [],
    },
)
