"""Packaging of slidercrank_rig_example: the metadata is in setup.cfg (ament_python layout)."""

from setuptools import setup

setup()
