"""Packaging of slidercrank_bringup: the metadata is in setup.cfg (ament_python layout)."""

from setuptools import setup

setup()
