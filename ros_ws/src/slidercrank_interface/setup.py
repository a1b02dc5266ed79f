"""Packaging of slidercrank_interface: the metadata is in setup.cfg (ament_python layout)."""

from setuptools import setup

setup()
