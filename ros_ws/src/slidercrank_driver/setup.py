"""Packaging of slidercrank_driver: the metadata is in setup.cfg (ament_python layout)."""

from setuptools import setup

setup()
