"""Packaging of slidercrank_analysis: the metadata is in setup.cfg (ament_python layout)."""

from setuptools import setup

setup()
