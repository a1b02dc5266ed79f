"""Packaging of slidercrank_model: metadata in setup.cfg, here only the compiled extension."""

from setuptools import Extension, setup

# The compiled plant step (integrator.make_stepper). Bit-for-bit equal to the Python reference
# only without contraction into fused multiply-adds and without -ffast-math.
fastcore = Extension(
    "slidercrank_model._fastcore",
    sources=["slidercrank_model/_fastcore.c"],
    extra_compile_args=["-ffp-contract=off", "-fno-fast-math"],
    libraries=["m"],
)

setup(ext_modules=[fastcore])
