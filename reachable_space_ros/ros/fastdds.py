"""The Fast DDS profile the node runs with: a shared-memory segment large enough for its messages.

Fast DDS (Jazzy's default rmw, rmw_fastrtps_cpp) sends a sample to a subscriber on the same host
through the publishing participant's shared-memory segment, in fragments of at most 64 KB (the
UDP transport's limit sets the fragment size of all transports). The default segment holds
512 KiB; when a fragment does not fit, Fast DDS reclaims the oldest fragments its readers have not
taken yet, and a reliable reader gets them again only through the NACK / resend exchange, ~10 ms
later. An end-effector polytope clipped by thousands of environment planes is up to ~600 KB
(its markers up to ~2 MB per tick), so such ticks reached their subscribers 12-25 ms late
(issue 14; measured with a standalone publisher/subscriber pair: a 590 KB message every 10 ms,
p99 latency 12 ms with the default segment, 2 ms with a 4 MiB one).

``fastdds.xml`` (next to this module) is Fast DDS's default transports (shared memory + UDPv4)
with a larger segment (its ``segment_size``). :func:`use_profile` points
``FASTRTPS_DEFAULT_PROFILES_FILE`` at it in the node's own process, before ``rclpy.init()``
creates its participant, unless the user configures Fast DDS already (a profile file of their
own, ``SKIP_DEFAULT_XML_FILE=1``, a ``DEFAULT_FASTRTPS_PROFILES.xml`` in the working directory,
``FASTDDS_BUILTIN_TRANSPORTS``) or runs another rmw. Only the publisher's segment matters:
subscribers need no profile. With ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps adds
its own default shared-memory and UDP transports to the profile's, so the node then has both
segments; the large one still carries every fragment (measured the same as without).
"""
from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

#: The shipped profile (docs/NODE.md, "Transport").
PROFILE = Path(__file__).with_name("fastdds.xml")
PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
#: The rmw implementations that read Fast DDS profiles ("" : Jazzy's default, rmw_fastrtps_cpp).
FASTDDS_RMWS = ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")
#: What tells us the user configures Fast DDS themselves (then the profile is not applied).
USER_SETTINGS = (PROFILE_ENV, "FASTDDS_DEFAULT_PROFILES_FILE", "FASTDDS_BUILTIN_TRANSPORTS")


def use_profile(environ: MutableMapping[str, str] | None = None,
                cwd: Path | None = None) -> str:
    """Point Fast DDS at the shipped profile unless the user configures Fast DDS already.

    Parameters
    ----------
    environ : mutable mapping, optional
        The process environment (default ``os.environ``, which the C libraries read: call this
        before ``rclpy.init()``).
    cwd : Path, optional
        The working directory, where Fast DDS also reads ``DEFAULT_FASTRTPS_PROFILES.xml``
        (default: the current one).

    Returns
    -------
    str
        One line for the log: what was applied, or why not.
    """
    env = os.environ if environ is None else environ
    rmw = env.get("RMW_IMPLEMENTATION", "")
    if rmw not in FASTDDS_RMWS:
        return f"transport: {rmw}, no Fast DDS profile"
    own = [name for name in USER_SETTINGS if env.get(name)]
    if env.get("SKIP_DEFAULT_XML_FILE") == "1":
        own.append("SKIP_DEFAULT_XML_FILE")
    if ((Path.cwd() if cwd is None else cwd) / "DEFAULT_FASTRTPS_PROFILES.xml").is_file():
        own.append("DEFAULT_FASTRTPS_PROFILES.xml")
    if own:
        return f"transport: Fast DDS as configured ({', '.join(own)}), not the node's profile"
    env[PROFILE_ENV] = str(PROFILE)
    return f"transport: the node's Fast DDS profile {PROFILE}"


__all__ = ["FASTDDS_RMWS", "PROFILE", "PROFILE_ENV", "USER_SETTINGS", "use_profile"]
