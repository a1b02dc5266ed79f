"""Network isolation and middleware defaults shared by every node and script of the project.

Fast DDS multicasts on the machine's network interface by default, so an emulator left running
would accept commands from any machine on the LAN. Every entry point of the project calls
:func:`apply_isolation_defaults` before ``rclpy.init``: discovery stays on this host unless the
user sets ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (e.g. ``SUBNET`` for the real rig's network) and the
domain id comes from ``ROS_DOMAIN_ID`` as usual. Both also point Fast DDS at the project's
profile (:data:`FASTDDS_PROFILES`, DataWriter defaults, see docs/recording-margin.md); a
realtime plant's process takes :data:`PLANT_REALTIME_PROFILES` instead
(:func:`use_plant_profiles`: asynchronous writers).
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from collections.abc import Mapping, MutableMapping
from pathlib import Path

DISCOVERY_RANGE_DEFAULT = "LOCALHOST"
# Fast DDS reads this file at the first participant; a value already set (even empty) wins.
PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
FASTDDS_PROFILES = Path(__file__).with_name("fastdds_profiles.xml")
RECORDER_PROFILES = Path(__file__).with_name("fastdds_recorder_profiles.xml")
PLANT_REALTIME_PROFILES = Path(__file__).with_name("fastdds_plant_realtime_profiles.xml")
# rmw_fastrtps makes every writer synchronous unless this is AUTO ("as the profile says").
PUBLICATION_MODE_ENV = "RMW_FASTRTPS_PUBLICATION_MODE"
PUBLICATION_MODE_AUTO = "AUTO"
# The recorder's range with its own profile: rmw leaves discovery and transports to the file.
RECORDER_DISCOVERY_RANGE = "SYSTEM_DEFAULT"


def apply_isolation_defaults(environ: MutableMapping[str, str] | None = None) -> None:
    """Set localhost-only discovery and the project's Fast DDS profile unless the caller chose.

    :param environ: the environment to change (``os.environ`` by default); values already set win.
    """
    env = os.environ if environ is None else environ
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", DISCOVERY_RANGE_DEFAULT)
    env.setdefault(PROFILES_ENV, str(FASTDDS_PROFILES))


def use_recorder_profiles(environ: MutableMapping[str, str] | None = None) -> None:
    """Give the recorder's process its own Fast DDS profile (UDP on the loopback, no shared
    memory: see the file) instead of the project's, with localhost discovery only.

    With ``LOCALHOST`` rmw_fastrtps gives the participant shared memory whatever the profile
    says, so the range becomes ``SYSTEM_DEFAULT`` (rmw leaves discovery and transports to the
    profile) and the profile itself restricts discovery to the loopback, as ``LOCALHOST`` does:
    unicast on 127.0.0.1, 127.0.0.1 as the initial peer, no multicast.

    A profile file of the user's own and another discovery range (``SUBNET``: the loopback-only
    transport would cut the recorder off the rig's network) are left alone. ``slidercrank-live``
    starts with it too: it joins running graphs, found sooner over UDP (docs/live.md); and so does
    ``slidercrank-controller``: one restarted after a stopped one hears samples (docs/realtime.md).
    """
    env = os.environ if environ is None else environ
    apply_isolation_defaults(env)
    if env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == DISCOVERY_RANGE_DEFAULT and env[PROFILES_ENV] == str(
        FASTDDS_PROFILES
    ):
        env[PROFILES_ENV] = str(RECORDER_PROFILES)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = RECORDER_DISCOVERY_RANGE


def use_plant_profiles(clock_mode: str, environ: MutableMapping[str, str] | None = None) -> bool:
    """Give a realtime plant's process asynchronous writers through a flow controller.

    Call before ``rclpy.init`` (rmw reads both variables when the participant is made). With
    ``clock_mode`` ``"realtime"`` and the project's own profile file (or none) in the
    environment, the file becomes :data:`PLANT_REALTIME_PROFILES` and
    ``RMW_FASTRTPS_PUBLICATION_MODE`` becomes ``AUTO`` (rmw_fastrtps forces synchronous
    writers otherwise). Its publish() then never waits while a recorder that came back is
    repaired (docs/recording-margin.md). Lockstep keeps synchronous writers: each sample waits
    for its command there, and the asynchronous hand-over costs that loop its throughput.
    A profile file of the user's own, or a publication mode the user set, is left alone.

    :param clock_mode: the plant's ``clock_mode`` parameter (``realtime`` or ``lockstep``).
    :param environ: the environment to change (``os.environ`` by default).
    :returns: true when the realtime profile was chosen.
    """
    env = os.environ if environ is None else environ
    apply_isolation_defaults(env)
    if clock_mode != "realtime" or env[PROFILES_ENV] != str(FASTDDS_PROFILES):
        return False
    if env.get(PUBLICATION_MODE_ENV, PUBLICATION_MODE_AUTO) != PUBLICATION_MODE_AUTO:
        return False
    env[PROFILES_ENV] = str(PLANT_REALTIME_PROFILES)
    env[PUBLICATION_MODE_ENV] = PUBLICATION_MODE_AUTO
    return True


def plant_profiles_mismatch(
    clock_mode: str, environ: Mapping[str, str] | None = None
) -> str | None:
    """Why the middleware profile of this process does not fit the plant's ``clock_mode``
    (None: it fits), as :func:`use_plant_profiles` would have chosen it.

    The choice is made from the arguments before ``rclpy.init``; should the parameter the node
    took differ, the run works, with the other clock's writers.
    """
    env = dict(os.environ if environ is None else environ)
    if env.get(PROFILES_ENV) == str(PLANT_REALTIME_PROFILES):
        if clock_mode == "realtime":
            return None
        return (
            f"clock_mode {clock_mode}: started with the realtime Fast DDS profile (asynchronous "
            "writers); lockstep runs slower with it"
        )
    if clock_mode == "realtime" and use_plant_profiles(clock_mode, env):
        return (
            "clock_mode realtime: started with the lockstep Fast DDS profile (synchronous "
            "writers: publish() may wait while a recorder that was stalled catches up)"
        )
    return None


def discovery_range(environ: MutableMapping[str, str] | None = None) -> str:
    """The discovery range this process joins with, as the user set it: ``LOCALHOST`` for a
    recorder that :func:`use_recorder_profiles` moved to ``SYSTEM_DEFAULT`` + its loopback
    profile (for the bag's provenance)."""
    env = os.environ if environ is None else environ
    rng = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "")
    if rng == RECORDER_DISCOVERY_RANGE and env.get(PROFILES_ENV) == str(RECORDER_PROFILES):
        return DISCOVERY_RANGE_DEFAULT
    return rng


DOMAIN_LOCK_DIR = Path(tempfile.gettempdir())
# Open lock files of the domain ids this process reserved: held (flock) until it exits.
_reserved: list[int] = []


def random_domain_id() -> int:
    """A private ROS domain id in 1..101 (0 is everyone's default; above 101 the ports of many
    participants on one host would collide), reserved on this host for this process's lifetime.

    Random alone, two of six concurrent test sessions on one machine share a domain about one
    time in seven (seen: a recorder taking a foreign lockstep plant's ``/clock``, which no
    namespace separates). So each id is claimed with an exclusive ``flock`` on
    ``slidercrank-domain-<id>.lock`` in the temporary directory, taken by no other process of
    the project while this one lives (the kernel releases it when the process ends, however it
    ends); ids that are taken are skipped. If every id is taken, or the lock cannot be made, a
    random one as before.
    """
    rng = random.SystemRandom()
    ids = rng.sample(range(1, 102), 101)
    for domain_id in ids:
        try:
            fd = os.open(
                DOMAIN_LOCK_DIR / f"slidercrank-domain-{domain_id}.lock",
                os.O_CREAT | os.O_RDWR,
                0o666,
            )
        except OSError:
            break
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _reserved.append(fd)
        return domain_id
    return ids[0]


def isolated_env(
    base: MutableMapping[str, str] | None = None, domain_id: int | None = None
) -> dict[str, str]:
    """Return a copy of the environment for a private test graph.

    Localhost-only discovery and a random (or the given) domain id in 1..101, so concurrent test
    runs on one machine never see each other's topics.

    :param base: the environment to copy (``os.environ`` by default).
    :param domain_id: the ROS domain id to use; random when ``None``.
    """
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(random_domain_id() if domain_id is None else domain_id)
    env.setdefault(PROFILES_ENV, str(FASTDDS_PROFILES))
    return env
