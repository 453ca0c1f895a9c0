"""Run untrusted or risky work in a forked child: a time limit, a memory limit, death with the parent.

    run_isolated(func, arg, *, timeout_s, memory_bytes, ...) -> func(arg)'s result
    die_with_parent(sig)                    prctl(PR_SET_PDEATHSIG): the one place it is called

Used by the C3D reader (ezc3d can segfault or spin forever on a malformed file, see `io.c3d_guard`)
and by the job worker. The child is a `fork` of the caller (no re-import: a few ms), limited to
`memory_bytes` of address space MORE than the parent maps at the fork (RLIMIT_AS), killed by the
kernel when the parent dies, and killed by the parent at `timeout_s`. It sends back one result
(pickled through a pipe), optionally preceded by progress fractions.

Outcomes in the parent:
- the result of `func(arg)`;
- an exception of a `passthrough` type (default `GaitlabError`) raised by `func`: re-raised as is
  (same type, same message);
- anything else raises `IsolatedFailure` with `kind`: "timeout", "memory" (MemoryError in the
  child), "crash" (the child died without a result: a native crash or a kill; `signal_name` says
  which), or "exception" (any other exception: `traceback` holds the child's traceback; a bug, or a
  native library's error the caller must translate);
- an exception raised by the caller's `watch()` (polled every `poll_s` while the child runs) kills
  the child and propagates (lost lease, cancellation, shutdown…).
"""

from __future__ import annotations

import contextlib
import ctypes
import faulthandler
import multiprocessing
import os
import pickle
import resource
import signal
import time
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

from gaitlab.pipeline.errors import GaitlabError

PR_SET_PDEATHSIG = 1
FAILURE_KINDS = ("timeout", "memory", "crash", "exception")


class IsolatedFailure(Exception):
    """The child gave no result (see the module docstring for `kind`)."""

    def __init__(self, kind: str, message: str, *, signal_name: str | None = None, child_traceback: str = ""):
        super().__init__(message)
        self.kind, self.signal_name, self.traceback = kind, signal_name, child_traceback


def die_with_parent(sig: int = signal.SIGKILL) -> None:
    """Ask the kernel to send `sig` to this process when its parent dies (Linux; no-op elsewhere).

    If the parent is already gone (re-parented to init), exit at once.
    """
    parent = os.getppid()
    with contextlib.suppress(OSError, AttributeError):  # no libc.so.6 / no prctl: not Linux
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, int(sig))
    if os.getppid() != parent:
        os._exit(1)


def run_isolated(
    func: Callable[..., Any],
    arg: Any,
    *,
    timeout_s: float,
    memory_bytes: int,
    passthrough: tuple[type[BaseException], ...] = (GaitlabError,),
    on_progress: Callable[[float], None] | None = None,
    watch: Callable[[], None] | None = None,
    poll_s: float = 0.2,
    quiet: bool = True,
) -> Any:
    """`func(arg)` (or `func(arg, progress)` when `on_progress` is given) in a forked child.

    `memory_bytes`: address space the child may map beyond what the parent maps at the fork.
    `quiet`: the child's stdout/stderr go to /dev/null (native libraries print; a crash dump would
    garble the CLI's output).
    """
    if not hasattr(os, "fork"):
        raise GaitlabError("isolated processing needs a POSIX system (os.fork); run gaitlab on Linux")
    receive, send = multiprocessing.Pipe(duplex=False)
    pid = os.fork()
    if pid == 0:  # the child: never returns
        receive.close()
        _child(func, arg, send, memory_bytes, passthrough, on_progress is not None, quiet)
    send.close()
    try:
        message = _wait(receive, pid, timeout_s, on_progress, watch, poll_s)
    finally:
        receive.close()
        _kill(pid)
    return _outcome(message[0], message[1])


def _child(
    func: Callable[..., Any],
    arg: Any,
    send: Connection,
    memory_bytes: int,
    passthrough: tuple[type[BaseException], ...],
    with_progress: bool,
    quiet: bool,
) -> None:
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the parent, which kills us
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        die_with_parent(signal.SIGKILL)
        if quiet:
            _silence_output()
        _limit_memory(memory_bytes)
        try:
            value = (
                func(arg, lambda fraction: send.send(("progress", float(fraction))))
                if with_progress
                else func(arg)
            )
            message: tuple[str, Any] = ("ok", value)
        except MemoryError:
            message = ("failure", ("memory", "it needed more memory than allowed"))
        except passthrough as error:
            message = ("raise", _picklable(error))
        except BaseException as error:  # reported to the parent as kind "exception"
            message = ("failure", ("exception", f"{type(error).__name__}: {error}", traceback.format_exc()))
        try:
            send.send(message)
        except (pickle.PicklingError, TypeError, AttributeError) as error:
            send.send(("failure", ("exception", f"the result cannot be sent back ({error})", "")))
    finally:
        os._exit(0)


def _picklable(error: BaseException) -> BaseException:
    """The exception itself when it survives pickling, else a GaitlabError with its message."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:  # any unpicklable exception is replaced by its message
        return GaitlabError(str(error))


def _silence_output() -> None:
    faulthandler.disable()
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    os.close(devnull)


def _limit_memory(memory_bytes: int) -> None:
    """Cap the child's address space at what it already maps plus `memory_bytes`."""
    with open("/proc/self/statm") as statm:
        mapped = int(statm.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    limit = mapped + int(memory_bytes)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def _wait(
    receive: Connection,
    pid: int,
    timeout_s: float,
    on_progress: Callable[[float], None] | None,
    watch: Callable[[], None] | None,
    poll_s: float,
) -> tuple[str, Any]:
    deadline = time.monotonic() + timeout_s
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise IsolatedFailure("timeout", f"it took longer than {timeout_s:g} s")
        if receive.poll(min(poll_s, remaining)):
            try:
                message = receive.recv()
            except EOFError:
                raise _died(pid) from None
            if message[0] != "progress":
                return message
            if on_progress is not None:
                on_progress(message[1])
        if watch is not None:
            watch()


def _died(pid: int) -> IsolatedFailure:
    status = _reap(pid)
    if status is not None and os.WIFSIGNALED(status):
        name = signal.Signals(os.WTERMSIG(status)).name
        return IsolatedFailure(
            "crash", f"its process was killed by signal {os.WTERMSIG(status)} ({name})", signal_name=name
        )
    code = os.waitstatus_to_exitcode(status) if status is not None else "unknown"
    return IsolatedFailure("crash", f"its process exited (status {code}) without a result")


def _reap(pid: int) -> int | None:
    try:
        return os.waitpid(pid, 0)[1]
    except ChildProcessError:
        return None


def _kill(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError):  # already gone
        os.kill(pid, signal.SIGKILL)
    _reap(pid)


def _outcome(kind: str, value: Any) -> Any:
    if kind == "ok":
        return value
    if kind == "raise":
        raise value
    failure_kind, message, *rest = value
    raise IsolatedFailure(failure_kind, message, child_traceback=rest[0] if rest else "")
