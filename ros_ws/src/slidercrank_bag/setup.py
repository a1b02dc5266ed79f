"""Packaging of slidercrank_bag: the metadata is in setup.cfg (ament_python layout)."""

from setuptools import setup

setup()
