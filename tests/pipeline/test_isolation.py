"""run_isolated: a forked child with a time limit, a memory limit and death with its parent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from gaitlab.pipeline.errors import GaitlabError, UnsupportedFile
from gaitlab.pipeline.isolation import IsolatedFailure, run_isolated

GB = 1024**3


def _raise_user_error(_):
    raise UnsupportedFile("told you")


def _crash(_):
    os.kill(os.getpid(), signal.SIGSEGV)


def test_result_comes_back():
    assert run_isolated(sum, [1, 2, 3], timeout_s=5, memory_bytes=GB) == 6


def test_hang_is_killed_at_the_time_limit():
    start = time.monotonic()
    with pytest.raises(IsolatedFailure, match=r"longer than 0\.5 s") as info:
        run_isolated(time.sleep, 30, timeout_s=0.5, memory_bytes=GB)
    assert info.value.kind == "timeout" and time.monotonic() - start < 3


def test_native_crash_is_a_crash_failure_and_we_survive():
    with pytest.raises(IsolatedFailure, match="SIGSEGV") as info:
        run_isolated(_crash, None, timeout_s=5, memory_bytes=GB)
    assert (info.value.kind, info.value.signal_name) == ("crash", "SIGSEGV")


def test_gaitlab_errors_pass_through_with_their_type_and_bugs_carry_a_traceback():
    with pytest.raises(UnsupportedFile, match=r"^told you$"):
        run_isolated(_raise_user_error, None, timeout_s=5, memory_bytes=GB)
    with pytest.raises(IsolatedFailure, match="ZeroDivisionError") as info:
        run_isolated(lambda x: 1 / x, 0, timeout_s=5, memory_bytes=GB)
    assert info.value.kind == "exception" and "Traceback" in info.value.traceback
    assert not issubclass(IsolatedFailure, GaitlabError)  # a bug is not a user's problem


def test_memory_is_capped():
    with pytest.raises(IsolatedFailure) as info:
        run_isolated(lambda _: bytearray(3 * GB), None, timeout_s=20, memory_bytes=GB)
    assert info.value.kind == "memory"


def test_progress_and_watch():
    seen: list[float] = []

    def work(n, progress):
        for k in range(n):
            progress((k + 1) / n)
        return "done"

    assert run_isolated(work, 4, timeout_s=5, memory_bytes=GB, on_progress=seen.append) == "done"
    assert seen == [0.25, 0.5, 0.75, 1.0]

    class Cancelled(Exception):
        pass

    def watch():
        raise Cancelled()

    start = time.monotonic()
    with pytest.raises(Cancelled):
        run_isolated(time.sleep, 30, timeout_s=60, memory_bytes=GB, watch=watch, poll_s=0.05)
    assert time.monotonic() - start < 3


def test_child_dies_with_its_parent(tmp_path):
    """A parent killed by SIGKILL (no clean-up runs) takes its isolated child with it (PDEATHSIG)."""
    pid_file = tmp_path / "child.pid"
    script = textwrap.dedent(f"""
        import os, time
        from gaitlab.pipeline.isolation import run_isolated
        def work(_):
            open({str(pid_file)!r}, "w").write(str(os.getpid()))
            time.sleep(60)
        run_isolated(work, None, timeout_s=60, memory_bytes=2**30)
    """)
    parent = subprocess.Popen([sys.executable, "-c", script])
    deadline = time.monotonic() + 20
    while not (pid_file.exists() and pid_file.read_text()) and time.monotonic() < deadline:
        time.sleep(0.05)
    child = int(pid_file.read_text())
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 5
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(child)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split()[2] != "Z"
    except FileNotFoundError:
        return False
