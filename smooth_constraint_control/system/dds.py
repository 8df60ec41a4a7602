"""The DDS side of a run: the Fast DDS profile its processes get, and the shared-memory files that
killed processes leave behind.

The profile (unless the user gave one with ``FASTRTPS_DEFAULT_PROFILES_FILE`` /
``FASTDDS_DEFAULT_PROFILES_FILE``): shared memory and UDP on the loopback interface only (the
builtin transports would bind UDP on every interface although discovery is LOCALHOST), and a
discovery that pairs five participants on one host within ~0.5 s (the default announces a new
participant 5 times at 0.1 s and then only every 3 s: two of them often found each other only
after ~3.5 s, measured here). A system over several hosts needs its own profile (README
"Reliability and security").

A process killed with SIGKILL leaves its Fast DDS shared-memory segment in /dev/shm; a live
segment's ``_el`` file is locked by its owner (Fast DDS' own zombie test), so
:func:`remove_zombie_segments` removes exactly the ones nobody holds.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

SHM_DIR = Path("/dev/shm")
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
DISCOVERY_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>scc_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>scc_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="smooth_constraint_control_run" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>scc_shm</transport_id>
        <transport_id>scc_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period><nanosec>100000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
"""


def environment(generated: Path) -> dict:
    """The environment of the run's processes: LOCALHOST discovery, unbuffered output, and the
    profile above (written into ``generated``) unless the user set one."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("PYTHONUNBUFFERED", "1")
    if not any(env.get(k) for k in PROFILE_VARS):
        profile = generated / "fastdds_profile.xml"
        profile.write_text(DISCOVERY_PROFILE)
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(profile)
    return env


def _held(lock: Path) -> bool:
    try:
        fd = os.open(lock, os.O_RDWR)
    except OSError:
        return True               # cannot tell: leave it
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)              # closing releases a lock taken here
    return False


def remove_zombie_segments(shm_dir: Path = SHM_DIR) -> list[str]:
    """Remove the Fast DDS shared-memory segments no live process holds; their names."""
    removed = []
    for lock in sorted(shm_dir.glob("fastrtps_*_el")):
        name = lock.name[:-len("_el")]
        if _held(lock):
            continue
        for path in (shm_dir / name, lock, shm_dir / f"sem.{name}_mutex"):
            try:
                path.unlink()
            except FileNotFoundError:
                pass
            except OSError:
                break             # another user's file: not ours to remove
        removed.append(name)
    return removed
