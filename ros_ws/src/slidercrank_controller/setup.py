"""Packaging of slidercrank_controller: the metadata is in setup.cfg (ament_python layout)."""

from setuptools import setup

setup()
