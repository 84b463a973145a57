"""The lock that keeps two flixpy processes from writing the same systems file at once.

:class:`FileLock` holds a lock file (see :func:`flixpy.transaction.lock_path`)
exclusively, writes who holds it (pid, host, command, start) into it, and
deletes it on release.  A second process waits, saying once who it waits
for, and after ``timeout`` seconds gives up with a :class:`FlixpyError`
naming the holder.

How the file is held depends on the operating system; each way is a
*backend* with the same three steps (hold, read the holder, let go):

``fcntl``
    POSIX ``flock`` on the open lock file.  The kernel releases it when the
    holder exits, however it exits.
``msvcrt``
    Windows ``msvcrt.locking`` of one byte far past the holder's details
    (a locked region cannot be read by others on Windows), released by the
    system when the holder exits.
``exclusive``
    The portable fallback where neither module exists: the lock file itself
    is the lock, made with ``O_CREAT | O_EXCL``.  A holder killed before it
    deletes the file leaves it behind; the next process removes it when its
    pid is gone (same host) or, with no readable details, when it is older
    than :data:`STALE_EMPTY_S`.

:func:`default_backend` picks the first available, in that order.
"""

from __future__ import annotations

import errno
import json
import os
import socket
import sys
import time
from pathlib import Path
from typing import Callable

from .errors import FlixpyError

__all__ = ["FileLock", "default_backend", "BACKENDS", "STALE_EMPTY_S", "windows_pid_alive"]

#: An exclusive lock file with no readable holder details older than this
#: (seconds) is taken to be left by a process killed while it was being made.
STALE_EMPTY_S = 60.0
#: Where the msvcrt backend locks its byte (beyond any holder details).
_MSVCRT_OFFSET = 1 << 20

_FLAGS = getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_BINARY", 0)


def _quiet(msg: str) -> None:
    pass


class _Held(Exception):
    """The lock is held by another process (``holder`` says who)."""

    def __init__(self, holder: str):
        super().__init__(holder)
        self.holder = holder


# ---------------------------------------------------------------------------
# backends: try_hold(path) -> fd (or raise _Held / OSError); let_go(path, fd)

class _FcntlBackend:
    name = "fcntl"

    def __init__(self):
        import fcntl
        self._fcntl = fcntl

    def try_hold(self, path: Path) -> int | None:
        """An fd holding ``path``'s lock, or None when the file locked is no
        longer the lock file (retry at once)."""
        fd = os.open(path, os.O_RDWR | os.O_CREAT | _FLAGS, 0o666)
        try:
            self._fcntl.flock(fd, self._fcntl.LOCK_EX | self._fcntl.LOCK_NB)
        except OSError as e:
            holder = _read_holder(fd)
            os.close(fd)
            if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise _Held(holder) from None
            raise
        return _still_the_lock_file(path, fd)

    def let_go(self, path: Path, fd: int) -> None:
        _unlink(path)               # still holding the lock: nobody else has it
        os.close(fd)                # closing releases the lock


class _MsvcrtBackend:
    name = "msvcrt"

    def __init__(self):
        import msvcrt
        self._msvcrt = msvcrt

    def try_hold(self, path: Path) -> int | None:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | _FLAGS, 0o666)
        try:
            os.lseek(fd, _MSVCRT_OFFSET, os.SEEK_SET)
            self._msvcrt.locking(fd, self._msvcrt.LK_NBLCK, 1)
        except OSError as e:
            holder = _read_holder(fd)
            os.close(fd)
            if e.errno in (errno.EACCES, errno.EDEADLK, errno.EAGAIN):
                raise _Held(holder) from None
            raise
        return _still_the_lock_file(path, fd)

    def let_go(self, path: Path, fd: int) -> None:
        try:
            os.lseek(fd, _MSVCRT_OFFSET, os.SEEK_SET)
            self._msvcrt.locking(fd, self._msvcrt.LK_UNLCK, 1)
        except OSError:
            pass
        os.close(fd)
        _unlink(path)               # Windows deletes no open file: after closing


class _ExclusiveBackend:
    """The lock file's existence is the lock (``O_CREAT | O_EXCL``)."""

    name = "exclusive"

    def try_hold(self, path: Path) -> int | None:
        try:
            return os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | _FLAGS, 0o666)
        except FileExistsError:
            pass
        try:
            fd = os.open(path, os.O_RDONLY | _FLAGS)
        except FileNotFoundError:
            return None             # released meanwhile: try again at once
        try:
            st = os.fstat(fd)
            seen = (st.st_ino, os.read(fd, 4096))
            info = _holder_info(fd)
        finally:
            os.close(fd)
        if _is_stale(info, time.time() - st.st_mtime):
            _break_stale(path, seen)
            return None
        raise _Held(_describe(info))

    def let_go(self, path: Path, fd: int) -> None:
        os.close(fd)
        _unlink(path)


def _is_stale(info: dict | None, age: float) -> bool:
    if info is None:
        return age > STALE_EMPTY_S
    if info.get("host") != socket.gethostname():
        return False                # cannot tell whether it lives: wait
    from .transaction import _pid_alive
    try:
        pid = int(info["pid"])
    except (KeyError, TypeError, ValueError):
        return age > STALE_EMPTY_S
    return pid != os.getpid() and not _pid_alive(pid)


def _break_stale(path: Path, seen: tuple) -> None:
    """Remove a lock file left by a dead process (``seen``: its inode and
    bytes as judged stale).  It is renamed aside first and checked again: if
    another process has meanwhile broken it and made its own, that one is
    put back (a hard link, which fails if a third has made one)."""
    aside = path.with_name(f"{path.name}.stale-{os.getpid()}")
    try:
        os.replace(path, aside)
    except OSError:
        return
    try:
        fd = os.open(aside, os.O_RDONLY | _FLAGS)
        try:
            now = (os.fstat(fd).st_ino, os.read(fd, 4096))
        finally:
            os.close(fd)
        if now != seen:
            os.link(aside, path)
    except OSError:
        pass
    _unlink(aside)


#: Backends by name, in the order :func:`default_backend` tries them.
BACKENDS = {"fcntl": _FcntlBackend, "msvcrt": _MsvcrtBackend, "exclusive": _ExclusiveBackend}


def default_backend() -> str:
    """The name of the first backend this Python can use (``fcntl`` on
    POSIX, ``msvcrt`` on Windows, else ``exclusive``)."""
    for name in ("fcntl", "msvcrt"):
        try:
            __import__(name)
        except ImportError:
            continue
        return name
    return "exclusive"


# ---------------------------------------------------------------------------

class FileLock:
    """An exclusive lock on a lock file, between processes (see the module).

    Parameters
    ----------
    path : path-like
        The lock file (see :func:`flixpy.transaction.lock_path`).
    what : str
        What is locked, for messages (e.g. the systems file's name).
    log : callable, optional
        Called once with "waiting for ..." when another process holds it.
    timeout : float or None
        Seconds to wait before giving up (None: no limit).
    hint : str
        Added to the message of an unwritable folder.
    backend : str, optional
        ``"fcntl"``, ``"msvcrt"`` or ``"exclusive"``; default
        :func:`default_backend`.
    """

    def __init__(self, path, what: str, log: Callable[[str], None] = _quiet,
                 timeout: float | None = None, hint: str = "", backend: str | None = None):
        self.path = Path(path)
        self.what = what
        self.log = log
        self.timeout = timeout
        self.hint = hint
        self.backend = BACKENDS[backend or default_backend()]()
        self.fd: int | None = None

    def __enter__(self) -> "FileLock":
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def acquire(self) -> None:
        from .transaction import os_error

        t0 = time.monotonic()
        said = False
        while True:
            try:
                fd = self.backend.try_hold(self.path)
            except _Held as held:
                waited = time.monotonic() - t0
                if self.timeout is not None and waited >= self.timeout:
                    raise FlixpyError(f"{self.what}: another flixpy process is writing it "
                                      f"({held.holder}); gave up after {waited:.0f} s") from None
                if not said:
                    self.log(f"{self.what}: waiting for another flixpy process to finish "
                             f"writing it ({held.holder})")
                    said = True
                time.sleep(0.05)
                continue
            except OSError as e:
                raise os_error(e, self.path, self.hint) from None
            if fd is not None:
                break
        self.fd = fd
        info = {"pid": os.getpid(), "host": socket.gethostname(),
                "command": " ".join(os.path.basename(a) if i == 0 else a
                                    for i, a in enumerate(sys.argv)),
                "since": time.strftime("%Y-%m-%d %H:%M:%S")}
        try:
            os.lseek(fd, 0, os.SEEK_SET)
            os.ftruncate(fd, 0)
            data = memoryview(json.dumps(info).encode("ascii") + b"\n")
            while data:
                data = data[os.write(fd, data):]
        except OSError as e:
            self.release()
            raise os_error(e, self.path, self.hint) from None

    def release(self) -> None:
        if self.fd is None:
            return
        self.backend.let_go(self.path, self.fd)
        self.fd = None


def _still_the_lock_file(path: Path, fd: int) -> int | None:
    """``fd`` if the file it locked is still ``path`` (a holder that finished
    deletes it; then the new one must be locked), else None (fd closed)."""
    try:
        same = os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino
    except FileNotFoundError:
        same = False
    if same:
        return fd
    os.close(fd)
    return None


def _holder_info(fd: int) -> dict | None:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        info = json.loads(os.read(fd, 4096).decode("ascii"))
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    return info if isinstance(info, dict) else None


def _describe(info: dict | None) -> str:
    try:
        return (f"pid {info['pid']} on {info['host']}, '{info['command']}', "
                f"since {info['since']}")
    except (KeyError, TypeError):
        return "its details are not written yet"


def _read_holder(fd: int) -> str:
    return _describe(_holder_info(fd))


def _unlink(path: Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def windows_pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists, on Windows (``OpenProcess``; there
    ``os.kill(pid, 0)`` would terminate it)."""
    import ctypes

    kernel32 = ctypes.WinDLL("kernel32", use_last_error=True)
    handle = kernel32.OpenProcess(0x1000, False, pid)   # PROCESS_QUERY_LIMITED_INFORMATION
    if not handle:
        return ctypes.get_last_error() == 5             # ERROR_ACCESS_DENIED: it exists
    try:
        code = ctypes.c_ulong()
        if not kernel32.GetExitCodeProcess(handle, ctypes.byref(code)):
            return True
        return code.value == 259                        # STILL_ACTIVE
    finally:
        kernel32.CloseHandle(handle)
