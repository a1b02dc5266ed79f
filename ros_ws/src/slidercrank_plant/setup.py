"""Packaging of slidercrank_plant: the metadata is in setup.cfg (ament_python layout)."""

from setuptools import setup

setup()
