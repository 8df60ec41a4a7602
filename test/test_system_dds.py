"""The DDS side of a run (system/dds.py) and what a run leaves on disk: shared-memory segments of
dead participants removed and live ones kept (Fast DDS' lock test, on fake files), the profile's
sockets bound to the loopback only (a real participant, its sockets read from /proc), the
launcher's generated files and temporary logs removed."""

from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import sys
import textwrap

from smooth_constraint_control.system import dds
from smooth_constraint_control.system.launcher import RunFolders


def _segment(shm, name: str) -> None:
    for path in (shm / name, shm / f"{name}_el", shm / f"sem.{name}_mutex"):
        path.write_bytes(b"x")


def test_only_the_segments_nobody_holds_are_removed(tmp_path):
    _segment(tmp_path, "fastrtps_dead")
    _segment(tmp_path, "fastrtps_alive")
    (tmp_path / "unrelated").write_bytes(b"x")
    fd = os.open(tmp_path / "fastrtps_alive_el", os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)         # a live participant holds its lock
        assert dds.remove_zombie_segments(tmp_path) == ["fastrtps_dead"]
    finally:
        os.close(fd)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fastrtps_alive", "fastrtps_alive_el", "sem.fastrtps_alive_mutex", "unrelated"]


def _udp_sockets(pid: int) -> set[tuple[str, int]]:
    """(local address, port) of the UDP sockets the process owns (inodes from /proc/<pid>/fd)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = set()
    with open("/proc/net/udp") as fh:
        for line in fh.readlines()[1:]:
            cols = line.split()
            if cols[9] in inodes:
                ip, port = cols[1].split(":")
                found.add((".".join(str(int(ip[i:i + 2], 16)) for i in (6, 4, 2, 0)), int(port, 16)))
    return found


PARTICIPANT = textwrap.dedent("""
    import sys, rclpy
    rclpy.init()
    node = rclpy.create_node("dds_probe")
    print("up", flush=True)
    sys.stdin.readline()
""")


def _receive_sockets(env: dict) -> set[tuple[str, int]]:
    """The sockets of a participant started with ``env`` on the RTPS ports of its domain (7400 +
    250 domain + offsets: where other participants send to it)."""
    proc = subprocess.Popen([sys.executable, "-c", PARTICIPANT], env=env, text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    try:
        assert proc.stdout.readline().strip() == "up"
        sockets = _udp_sockets(proc.pid)
    finally:
        proc.stdin.close()
        proc.wait(10)
    base = 7400 + 250 * int(env["ROS_DOMAIN_ID"])
    return {(ip, port) for ip, port in sockets if base <= port < base + 250}


def test_the_profile_receives_on_the_loopback_only():
    """With the run's profile every receive socket is bound to 127.0.0.1; with the builtin
    transports (no profile) the same participant receives on every interface (0.0.0.0)."""
    builtin = {k: v for k, v in os.environ.items() if k not in dds.PROFILE_VARS}
    env = {**builtin, **dds.profile_settings(builtin)}
    ours = _receive_sockets(env)
    assert ours and {ip for ip, _ in ours} == {"127.0.0.1"}, ours
    assert "0.0.0.0" in {ip for ip, _ in _receive_sockets(builtin)}


def test_the_user_profile_is_used_unchanged(monkeypatch):
    monkeypatch.delenv("FASTDDS_DEFAULT_PROFILES_FILE", raising=False)
    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    assert dds.environment()["FASTRTPS_DEFAULT_PROFILES_FILE"].endswith("fastdds_run_profile.xml")
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", "/some/where.xml")
    assert dds.environment()["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/some/where.xml"
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in dds.profile_settings(dict(os.environ))


def test_run_folders_keep_only_what_the_user_asked_for(tmp_path):
    temp = RunFolders.make(None, "x")
    (temp.generated / "p.yaml").write_text("x")
    assert temp.clean(ok=True) is False and not temp.logs.exists()
    failed = RunFolders.make(None, "x")
    assert failed.clean(ok=False) is True and failed.logs.exists() and not failed.generated.exists()
    mine = RunFolders.make(tmp_path / "logs", "x")
    assert mine.clean(ok=True) is True and mine.logs.exists() and not mine.generated.exists()
    shutil.rmtree(failed.logs)
