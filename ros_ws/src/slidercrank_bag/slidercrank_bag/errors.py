"""The error every module of the bag package raises for a bag it cannot write or read."""

from __future__ import annotations


class BagError(RuntimeError):
    """A bag cannot be written or read; the message says which file and why."""
