"""The DDS side of a run: the Fast DDS profile its processes get, and the shared-memory files that
killed processes leave behind.

The profile ``config/fastdds_run_profile.xml`` (unless the user gave one with ``FASTRTPS_DEFAULT_PROFILES_FILE`` /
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
from typing import Mapping

from smooth_constraint_control.contract.paths import config_path

SHM_DIR = Path("/dev/shm")
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
PROFILE_FILE = "fastdds_run_profile.xml"   # in config/


def profile_settings(env: Mapping[str, str]) -> dict[str, str]:
    """The variables a run sets on top of ``env``: LOCALHOST discovery and the package's profile
    (``config/fastdds_run_profile.xml``), each unless the user set it. The launch file sets the
    same."""
    out = {}
    if not env.get("ROS_AUTOMATIC_DISCOVERY_RANGE"):
        out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if not any(env.get(k) for k in PROFILE_VARS):
        out["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(config_path(PROFILE_FILE))
    return out


def unless_set(env: Mapping[str, str], wanted: Mapping[str, str]) -> dict[str, str]:
    """The variables of ``wanted`` that ``env`` does not set already (a user's own win)."""
    return {k: v for k, v in wanted.items() if not env.get(k)}


def environment() -> dict:
    """The environment of the run's processes: ``os.environ``, :func:`profile_settings` and
    unbuffered output."""
    env = dict(os.environ)
    env.update(profile_settings(env))
    env.setdefault("PYTHONUNBUFFERED", "1")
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
