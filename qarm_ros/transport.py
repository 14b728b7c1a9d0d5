"""DDS transport settings every process of the package starts with: non-blocking UDP sends, and
the isolation of a run's graph (its own domain, localhost-only discovery, quick announcements)."""

from __future__ import annotations

import os
import random
import time
from collections.abc import MutableMapping
from pathlib import Path

# Fast DDS's own transports (shared memory and UDPv4), with UDP sends that never wait: on a full
# socket the datagram counts as lost and reliable topics repair it. With the default blocking
# send a publish waits as long as a dead link lasts (the queue of a neighbour that does not
# answer ARP holds the socket's whole send buffer), and the arm's loop with it. (Under
# ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST rmw_fastrtps picks a loopback UDP transport of its own.)
NONBLOCKING_TRANSPORTS = ("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT?non_blocking=true")
PROFILE_FILES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")  # Fast DDS 2.x, 3.x
TRANSPORT_SETTINGS = ("FASTDDS_BUILTIN_TRANSPORTS", *PROFILE_FILES)
DISCOVERY_PROFILE = "fastdds_discovery.xml"  # config/: participants announce every 0.25 s (not 3 s)


def discovery_profile() -> str:
    """The package's own Fast DDS profile (DISCOVERY_PROFILE): it configures discovery, not transports."""
    from qarm_ros.files import config_dir  # YAML and the ament index: not for every node's start

    return str(config_dir() / DISCOVERY_PROFILE)


def quick_discovery(env: MutableMapping[str, str]) -> bool:
    """Point Fast DDS at DISCOVERY_PROFILE in `env` (before rclpy.init) unless a profile file is set there
    (the user's own); True if set. A run's nodes then find each other within 0.25 s of starting."""
    if any(k in env for k in PROFILE_FILES):
        return False
    env.update(dict.fromkeys(PROFILE_FILES, discovery_profile()))
    return True


def nonblocking_sends(env: MutableMapping[str, str]) -> bool:
    """Set NONBLOCKING_TRANSPORTS in `env` (before rclpy.init) unless transports are configured there; True if set.
    The package's own discovery profile configures no transport, so it does not count."""
    if any(k in env and not (k in PROFILE_FILES and Path(env[k]).name == DISCOVERY_PROFILE)
           for k in TRANSPORT_SETTINGS):
        return False
    env[NONBLOCKING_TRANSPORTS[0]] = NONBLOCKING_TRANSPORTS[1]
    return True


def random_domain(low: int, high: int) -> int:
    """A ROS_DOMAIN_ID in [low, high], different for every process and call."""
    return random.Random(os.getpid() ^ time.time_ns() ^ int.from_bytes(os.urandom(4), "little")).randint(low, high)


def worker_domain(base: int, worker: str, low: int, high: int) -> int:
    """The ROS_DOMAIN_ID of pytest-xdist worker `worker` (gw<k>): the session's `base` shifted by k + 1
    within [low, high], so the workers of one session never share a graph (nor the session's own)."""
    k = int(worker.removeprefix("gw") or 0)
    span = high - low + 1
    return low + (base - low + k + 1) % span


def isolated_env(env: MutableMapping[str, str], low: int = 110, high: int = 200, keep_domain: bool = True,
                 discovery: str = "LOCALHOST") -> MutableMapping[str, str]:
    """`env` for a private DDS graph: a random ROS_DOMAIN_ID in [low, high] (unless one is set and
    `keep_domain`), discovery limited to `discovery` (set only if absent, unless `keep_domain` is
    False), no static peers from outside and quick announcements (quick_discovery). Changed in place
    and returned."""
    if not keep_domain or "ROS_DOMAIN_ID" not in env:
        env["ROS_DOMAIN_ID"] = str(random_domain(low, high))
    if keep_domain:
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", discovery)
    else:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery
        env.pop("ROS_STATIC_PEERS", None)
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    quick_discovery(env)
    return env
