"""Core tier: a random ROS domain id is reserved on this host while its process lives."""

from __future__ import annotations

import fcntl
import os
import sys

import pytest

from helpers import run_to_end
from slidercrank_interface import ros_env


def test_each_domain_id_is_reserved_once_per_host(tmp_path, monkeypatch):
    monkeypatch.setattr(ros_env, "DOMAIN_LOCK_DIR", tmp_path)
    monkeypatch.setattr(ros_env, "_reserved", [])
    ids = [ros_env.random_domain_id() for _ in range(5)]
    assert len(set(ids)) == 5 and all(1 <= i <= 101 for i in ids)
    # Another process cannot take a reserved one: its lock is held.
    for i in ids:
        fd = os.open(tmp_path / f"slidercrank-domain-{i}.lock", os.O_RDWR)
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
    # A child process of the project skips them all.
    code = (
        "import sys; from pathlib import Path; from slidercrank_interface import ros_env; "
        f"ros_env.DOMAIN_LOCK_DIR = Path({str(tmp_path)!r}); "
        "print(ros_env.random_domain_id())"
    )
    other = run_to_end(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        what="the child to pick a domain",
    )
    assert int(other.stdout) not in ids
    for fd in ros_env._reserved:
        os.close(fd)


def test_all_taken_falls_back_to_a_random_id(tmp_path, monkeypatch):
    monkeypatch.setattr(ros_env, "DOMAIN_LOCK_DIR", tmp_path / "missing")  # cannot lock at all
    assert 1 <= ros_env.random_domain_id() <= 101
