"""The removal of the shared-memory files of dead Fast DDS participants: files whose lock a
live process holds stay, the others go."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys

from degwec_system.shm import clean_dead_segments


def _segment(folder, name: str, port: bool = False) -> None:
    (folder / name).write_bytes(b"\0" * 64)
    (folder / f"{name}_el").write_bytes(b"")
    if port:
        (folder / f"sem.{name}_mutex").write_bytes(b"")


def test_only_the_files_nobody_holds_are_removed(tmp_path):
    _segment(tmp_path, "fastrtps_0123456789abcdef")  # its owner is dead
    _segment(tmp_path, "fastrtps_port7011", port=True)  # dead too
    _segment(tmp_path, "fastrtps_fedcba9876543210")  # held by a live process below
    (tmp_path / "unrelated_el").write_bytes(b"")
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time; "
         "fd = os.open(sys.argv[1], os.O_RDONLY); fcntl.flock(fd, fcntl.LOCK_EX); "
         "print('held', flush=True); time.sleep(60)",
         str(tmp_path / "fastrtps_fedcba9876543210_el")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        removed = clean_dead_segments(tmp_path)
    finally:
        holder.kill()
        holder.wait()
    assert sorted(removed) == sorted([
        "fastrtps_0123456789abcdef", "fastrtps_0123456789abcdef_el",
        "fastrtps_port7011", "fastrtps_port7011_el", "sem.fastrtps_port7011_mutex"])
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["fastrtps_fedcba9876543210", "fastrtps_fedcba9876543210_el",
                    "unrelated_el"]
    # the lock it checked is free again for its owner
    fd = os.open(tmp_path / "fastrtps_fedcba9876543210_el", os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.close(fd)


def test_a_missing_directory_is_nothing_to_clean(tmp_path):
    assert clean_dead_segments(tmp_path / "none") == []
