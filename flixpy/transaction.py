"""Writing files so that a failure changes nothing.

Every file flixpy writes goes through :class:`Transaction`: the caller
*stages* the complete bytes of each output (an HDF5 file built in memory,
the text of a ``.Qdr``, m-files), and :meth:`Transaction.commit`

1. checks every target (a folder or a device in the way, a missing folder)
   before it writes anything;
2. writes each output to a temporary file beside its target, named
   ``.<name>.flixpy-<pid>-<8 hex>.tmp``, with the target's current mode (a
   new file gets the umask's default), and ``fsync``\\ s it;
3. with more than one output, writes a *commit journal* listing the
   temporary files and their targets (itself by temporary file and rename);
4. renames each temporary file over its target, syncs the folders, and
   deletes the journal.

A failure in steps 1-2 (full disk, read-only folder, a folder where a file
should be) deletes the temporary files and raises a :class:`FlixpyError`:
every target is byte-identical to what it was.  A process killed in step 4
leaves the journal; the next writer of those files (:func:`recover`, which a
run calls first) completes the renames, so the outputs are all new.  Killed
in step 2 or 3, the process leaves temporary files and no journal: the targets
are all old, and :func:`remove_stale_temps` deletes the leftovers of a
process that no longer exists.

:class:`FileLock` (:mod:`flixpy.filelock`, imported here) is the lock that
keeps two runs from writing the same systems file at once.

Two checks of what the files are: :func:`check_output_name` and
:func:`check_inside` keep a file name an input gives for an output inside
the output folder; :func:`read_regular_file` reads only a regular file (a
FIFO or a device is refused without blocking), at most a given size.
"""

from __future__ import annotations

import errno
import json
import os
import re
import secrets
import stat
from pathlib import Path
from typing import Callable

from .errors import FlixpyError
from .filelock import FileLock, windows_pid_alive

__all__ = ["Transaction", "FileLock", "recover", "remove_stale_temps", "write_file",
           "os_error", "check_regular_file", "check_folder", "check_target", "journal_path",
           "lock_path", "check_output_name", "check_inside", "read_regular_file"]

_CHUNK = 1 << 20
_TEMP_RE = re.compile(r"^\.(?P<name>.+)\.flixpy-(?P<pid>[0-9]+)-[0-9a-f]{8}\.tmp$")
JOURNAL_VERSION = 1


def _quiet(msg: str) -> None:
    pass


# ---------------------------------------------------------------------------
# messages

def os_error(exc: OSError, path, hint: str = "", *, changed: bool = False) -> FlixpyError:
    """A one-line :class:`FlixpyError` for an OS error writing ``path``.

    ``hint`` (the caller's words for writing somewhere else, e.g. the
    command line's option) is added where the user can avoid the problem
    that way.
    """
    path = Path(path)
    what = exc.strerror or str(exc)
    kept = "" if changed else "; nothing was changed"
    code = exc.errno
    if code in (errno.EACCES, errno.EPERM, errno.EROFS):
        folder = path if path.is_dir() else path.parent
        return FlixpyError(f"{_folder_name(folder)}: folder is not writable ({what}){hint}")
    if code in (errno.ENOSPC, errno.EDQUOT):
        return FlixpyError(f"{path}: cannot write: {what.lower()}{kept}")
    if code == errno.EISDIR:
        return FlixpyError(f"{path}: is a folder; cannot write a file there{hint}")
    if code == errno.ENOENT and not path.parent.is_dir():
        return FlixpyError(f"{_folder_name(path.parent)}: no such folder (flixpy creates "
                           f"only the files you name)")
    return FlixpyError(f"{path}: cannot write: {what}{kept}")


def _folder_name(folder: Path) -> str:
    s = str(folder)
    return s if s not in ("", ".") else "the current folder"


def check_regular_file(path, what: str = "input file") -> Path:
    """``path`` if it is a regular file (after symbolic links), else a
    :class:`FlixpyError`: flixpy does not read devices, FIFOs or sockets
    (``/dev/zero`` never ends, a FIFO blocks)."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise FlixpyError(f"{path}: no such {what}") from None
    except OSError as e:
        raise FlixpyError(f"{path}: cannot read: {e.strerror or e}") from None
    if stat.S_ISDIR(st.st_mode):
        raise FlixpyError(f"{path}: is a folder, not a{'n' if what[0] in 'aeiou' else ''} {what}")
    if not stat.S_ISREG(st.st_mode):
        raise FlixpyError(f"{path}: not a regular file ({_kind(st.st_mode)}); "
                          f"expected a{'n' if what[0] in 'aeiou' else ''} {what}")
    return path


def read_regular_file(path, what: str = "input file", limit: int | None = None) -> bytes:
    """The bytes of ``path`` if it is a regular file (after symbolic links) of
    at most ``limit`` bytes (None: any size).

    The file is checked before it is opened (``os.stat``), opened with
    ``O_NONBLOCK`` (opening a FIFO for reading otherwise waits for a writer)
    and checked again on the open file (``os.fstat``), so that a FIFO, a
    device (``/dev/urandom`` never ends) or a socket is refused, never read.
    At most ``limit + 1`` bytes are read, whatever the size says.

    Raises
    ------
    FlixpyError
        Naming the file (``error.file``): no such file, a folder, not a
        regular file, larger than ``limit``, or the system's reason.
    """
    path = Path(path)
    fname = str(path)
    a = "an" if what[0] in "aeiou" else "a"

    def refuse(st) -> None:
        if stat.S_ISDIR(st.st_mode):
            raise FlixpyError(f"is a folder, not {a} {what}", file=fname)
        if not stat.S_ISREG(st.st_mode):
            raise FlixpyError(f"not a regular file ({_kind(st.st_mode)}); expected {a} {what}",
                              file=fname)
        if limit is not None and st.st_size > limit:
            raise FlixpyError(_too_large(st.st_size, limit, what), file=fname)

    try:
        refuse(os.stat(path))
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise FlixpyError(f"no such {what}", file=fname) from None
    except OSError as e:
        raise FlixpyError(f"cannot read the {what}: {e.strerror or e}", file=fname) from None
    try:
        refuse(os.fstat(fd))              # the file opened is the one checked
        chunks, size = [], 0
        while True:
            chunk = os.read(fd, _CHUNK if limit is None else min(_CHUNK, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if limit is not None and size > limit:
                raise FlixpyError(_too_large(size, limit, what, more=True), file=fname)
    except OSError as e:
        raise FlixpyError(f"cannot read the {what}: {e.strerror or e}", file=fname) from None
    finally:
        os.close(fd)
    return b"".join(chunks)


def _too_large(size: int, limit: int, what: str, more: bool = False) -> str:
    return (f"{'more than ' if more else ''}{limit if more else size} bytes: too large for "
            f"{'an' if what[0] in 'aeiou' else 'a'} {what} (at most {limit} bytes)")


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a file"


def check_folder(folder, hint: str = "") -> None:
    """Raise the 'folder is not writable' / 'no such folder' error early,
    before long work whose results could not be written."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FlixpyError(f"{_folder_name(folder)}: no such folder (flixpy creates only "
                          f"the files you name)")
    if not os.access(folder, os.W_OK | os.X_OK):
        code = errno.EACCES
        try:
            if os.statvfs(folder).f_flag & os.ST_RDONLY:
                code = errno.EROFS
        except (OSError, AttributeError):       # AttributeError: no statvfs (Windows)
            pass
        raise os_error(OSError(code, os.strerror(code)), folder / "x", hint)


# ---------------------------------------------------------------------------
# output names an input file gives

_DRIVE = re.compile(r"^[A-Za-z]:")


def check_output_name(name: str, what: str) -> str:
    """``name`` if, as a file name an input file gives for an output, it stays
    inside the output folder: not absolute (``/x.m``, ``\\x.m``, ``C:x.m``)
    and without ``..``; else a :class:`FlixpyError` (an untrusted input must
    not overwrite a user's ``startup.m``).  :func:`check_inside` checks the
    name against the folder once it is known (symbolic links)."""
    shown = name if len(name) <= 200 else name[:197] + "..."
    if os.path.isabs(name) or name.startswith(("/", "\\")) or _DRIVE.match(name):
        raise FlixpyError(f"{what} '{shown}' is an absolute path: expected a file name "
                          "relative to the output folder")
    if ".." in name:
        raise FlixpyError(f"{what} '{shown}' contains '..': expected a file name inside "
                          "the output folder")
    return name


def check_inside(target, folder, given: str, what: str) -> Path:
    """``target`` (``folder`` / ``given``) if it resolves inside ``folder``
    after symbolic links (of its folders and of the file itself), else a
    :class:`FlixpyError`; ``given`` is also checked by :func:`check_output_name`."""
    check_output_name(given, what)
    target, folder = Path(target), Path(folder)
    real_folder = os.path.realpath(folder)
    real = os.path.realpath(target)
    if os.path.commonpath([real_folder, real]) != real_folder or real == real_folder:
        shown = given if len(given) <= 200 else given[:197] + "..."
        raise FlixpyError(f"{what} '{shown}' resolves outside the output folder (to {real}, "
                          f"through a symbolic link): expected a file inside {_folder_name(folder)}")
    return target


# ---------------------------------------------------------------------------
# low-level steps

def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view[:_CHUNK])
        view = view[n:]


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass   # some file systems do not sync folders; the data is synced
    finally:
        os.close(fd)


def _temp_for(target: Path) -> Path:
    return target.with_name(f".{target.name}.flixpy-{os.getpid()}-{secrets.token_hex(4)}.tmp")


def _write_temp(target: Path, data: bytes) -> Path:
    """Write ``data`` to a new temporary file beside ``target`` (synced,
    with the target's mode); return its path."""
    tmp = _temp_for(target)
    try:
        old = os.stat(target)
    except FileNotFoundError:
        old = None
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0)
    fd = os.open(tmp, flags, 0o666)          # the umask applies: the default mode
    try:
        if old is not None and hasattr(os, "fchown"):   # POSIX; Windows has no modes to keep
            os.fchmod(fd, stat.S_IMODE(old.st_mode))
            if (old.st_uid, old.st_gid) != (os.geteuid(), os.getegid()):
                try:
                    os.fchown(fd, old.st_uid, old.st_gid)
                except OSError:
                    pass
        _write_all(fd, data)
        os.fsync(fd)
    except BaseException:
        os.close(fd)
        _unlink(tmp)
        raise
    os.close(fd)
    return tmp


def _unlink(path: Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _resolve(path: Path) -> Path:
    """The file a write to ``path`` replaces: a symbolic link's target."""
    if path.is_symlink():
        return Path(os.path.realpath(path))
    return path


def check_target(path, hint: str = "") -> None:
    """Refuse, before any work, a target that is a folder or not a regular file."""
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise os_error(e, path, hint) from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise FlixpyError(f"{path}: is a folder; cannot write a file there{hint}")
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise FlixpyError(f"{path}: not a regular file ({_kind(st.st_mode)}); flixpy "
                          f"writes only regular files{hint}")


# ---------------------------------------------------------------------------
# the transaction

def journal_path(target) -> Path:
    """The commit journal of the outputs written with ``target`` first."""
    target = Path(target)
    return target.with_name(f".{target.stem}.flixpy-commit")


class Transaction:
    """Outputs that are replaced together, or not at all.

    Parameters
    ----------
    hint : str, optional
        Added to a 'folder is not writable' message: how to write elsewhere.
    journal : path-like, optional
        Commit journal (default: :func:`journal_path` of the first output).

    Examples
    --------
    >>> t = Transaction()
    >>> t.add("T20.h5", h5_bytes)            # doctest: +SKIP
    >>> t.add("T20.Qdr", qdr_text)           # doctest: +SKIP
    >>> t.commit()                           # doctest: +SKIP
    """

    def __init__(self, hint: str = "", journal=None):
        self.hint = hint
        self.journal = Path(journal) if journal is not None else None
        self.files: dict[Path, bytes] = {}
        self._make_folders: list[Path] = []

    def add(self, path, data: bytes | str) -> Path:
        """Stage the complete content of one output (str: UTF-8 text)."""
        path = Path(path)
        if isinstance(data, str):
            data = data.encode("utf-8", "surrogateescape")
        self.files[path] = bytes(data)
        return path

    def make_folder(self, folder, parents: bool = False) -> None:
        """Create ``folder`` at commit if it is missing (with ``parents``,
        the missing folders above it too; else its parent must exist); a
        failed commit removes what it created."""
        folder = Path(folder)
        chain = [folder]
        if parents:
            chain = [p for p in reversed(folder.parents) if str(p) not in ("", ".")] + [folder]
        for f in chain:
            if f not in self._make_folders:
                self._make_folders.append(f)

    def commit(self) -> list[Path]:
        """Write every staged output; see the module docstring.

        Returns
        -------
        list of Path
            The outputs, in the order they were staged.

        Raises
        ------
        FlixpyError
            Nothing was changed (unless the message says so).
        """
        if not self.files:
            return []
        targets = {p: _resolve(p) for p in self.files}
        journal = self.journal or journal_path(next(iter(targets.values())))
        _finish_dead_commit(journal)
        for folder in dict.fromkeys(r.parent for r in targets.values()):
            remove_stale_temps(folder, [r.name for r in targets.values() if r.parent == folder])
        made_folders: list[Path] = []
        temps: list[tuple[Path, Path]] = []
        try:
            for folder in self._make_folders:
                if not folder.is_dir():
                    try:
                        folder.mkdir()
                    except FileNotFoundError:
                        raise FlixpyError(f"{folder}: cannot create this folder: "
                                          f"{_folder_name(folder.parent)} does not exist") from None
                    except FileExistsError:
                        raise FlixpyError(f"{folder}: is not a folder{self.hint}") from None
                    made_folders.append(folder)
            for p, real in targets.items():
                check_target(real, self.hint)
            for p, real in targets.items():
                try:
                    temps.append((_write_temp(real, self.files[p]), real))
                except OSError as e:
                    raise os_error(e, p, self.hint) from None
            if len(temps) > 1:
                try:
                    _write_journal(journal, temps)
                except OSError as e:
                    raise os_error(e, journal, self.hint) from None
            else:
                journal = None
        except BaseException:
            for tmp, _ in temps:
                _unlink(tmp)
            for folder in reversed(made_folders):
                try:
                    folder.rmdir()
                except OSError:
                    pass
            raise
        # the point of no return: from here on the outputs become the new ones
        _apply(temps, journal)
        return list(self.files)


def _write_journal(journal: Path, temps) -> None:
    base = journal.parent
    doc = {"flixpy-commit": JOURNAL_VERSION, "pid": os.getpid(),
           "files": [[os.path.relpath(t, base), os.path.relpath(r, base)] for t, r in temps]}
    tmp = _write_temp(journal, (json.dumps(doc, indent=1) + "\n").encode("ascii"))
    try:
        os.replace(tmp, journal)
    except BaseException:
        _unlink(tmp)
        raise
    _fsync_dir(base)


def _apply(temps, journal: Path | None) -> None:
    folders = []
    try:
        for tmp, real in temps:
            os.replace(tmp, real)
            if real.parent not in folders:
                folders.append(real.parent)
    except OSError as e:
        where = f"; run again to complete it (journal {journal})" if journal else ""
        raise FlixpyError(f"{real}: the outputs were written but could not all be put in "
                          f"place: {e.strerror or e}{where}") from None
    for folder in folders:
        _fsync_dir(folder)
    if journal is not None:
        _unlink(journal)
        _fsync_dir(journal.parent)


def _finish_dead_commit(journal: Path) -> None:
    """A journal left where this commit writes its own: complete it if the
    process that wrote it is gone; refuse while it runs."""
    if not os.path.lexists(journal):
        return
    try:
        pid = int(json.loads(_read_journal(journal)).get("pid", -1))
    except (FlixpyError, ValueError, AttributeError, TypeError):
        pid = -1
    if pid > 0 and pid != os.getpid() and _pid_alive(pid):
        raise FlixpyError(f"{journal.parent / journal.name}: another flixpy process (pid {pid}) "
                          "is writing these files; try again when it has finished")
    recover(journal)


def recover(journal, log: Callable[[str], None] = _quiet) -> list[Path]:
    """Complete a commit that a killed process left half done.

    Call it holding the lock of the files the journal lists.  Returns the
    outputs put in place (empty when there was no journal).
    """
    journal = Path(journal)
    if not os.path.lexists(journal):
        return []
    try:
        text = _read_journal(journal)
    except (FlixpyError, UnicodeDecodeError) as e:
        why = e.message.removeprefix("cannot read the commit journal: ") \
            if isinstance(e, FlixpyError) else str(e)
        raise FlixpyError(f"{journal}: cannot read the commit journal of an interrupted "
                          f"run: {why}") from None
    try:
        doc = json.loads(text)
        pairs = [(journal.parent / t, journal.parent / r) for t, r in doc["files"]]
        if not all(_is_temp_of(tmp, real) for tmp, real in pairs):
            raise ValueError("a file that is not a temporary file beside its target")
    except (ValueError, KeyError, TypeError):
        raise FlixpyError(f"{journal}: damaged commit journal of an interrupted run; "
                          "check the files it names and delete it") from None
    done = []
    for tmp, real in pairs:
        if os.path.lexists(tmp):
            try:
                os.replace(tmp, real)
            except OSError as e:
                raise FlixpyError(f"{real}: cannot complete the interrupted commit: "
                                  f"{e.strerror or e}") from None
            done.append(real)
    for folder in {r.parent for _, r in pairs}:
        _fsync_dir(folder)
    _unlink(journal)
    _fsync_dir(journal.parent)
    if done:
        log(f"completed the interrupted commit of {', '.join(p.name for p in done)}")
    return done


def _is_temp_of(tmp: Path, real: Path) -> bool:
    """Whether ``tmp`` is named as flixpy names a temporary file of ``real``,
    beside it (a journal planted by someone else cannot move other files)."""
    m = _TEMP_RE.match(tmp.name)
    return (m is not None and m.group("name") == real.name
            and os.path.normpath(tmp.parent) == os.path.normpath(real.parent))


#: The largest commit journal read: a journal names each output twice (some
#: 200 bytes); a run writes a few dozen.
_MAX_JOURNAL_BYTES = 1 << 20


def _read_journal(journal: Path) -> str:
    """The text of a commit journal (a regular file: a FIFO put in its place
    does not block the run that completes it)."""
    return read_regular_file(journal, "commit journal", limit=_MAX_JOURNAL_BYTES).decode("ascii")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    if os.name == "nt":                 # there os.kill(pid, 0) would end the process
        return windows_pid_alive(pid)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except (OverflowError, ValueError):
        return False
    return True


def remove_stale_temps(folder, names=(), log: Callable[[str], None] = _quiet) -> list[Path]:
    """Delete the temporary files of flixpy processes that no longer exist.

    Only names of flixpy's own pattern are touched: ``.<name>.flixpy-<pid>-
    <8 hex>.tmp`` whose process is gone and, for each name in ``names``,
    ``<name>.XXXXXXXX.tmp`` (what flixpy 0.1 left behind).
    """
    folder = Path(folder)
    legacy = [re.compile(re.escape(n) + r"\.[a-z0-9_]{8}\.tmp$") for n in names]
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return []
    for e in entries:
        m = _TEMP_RE.match(e.name)
        stale = (m is not None and not _pid_alive(int(m.group("pid")))) or \
            any(r.match(e.name) for r in legacy)
        if stale and e.is_file(follow_symlinks=False):
            _unlink(Path(e.path))
            removed.append(Path(e.path))
    if removed:
        log(f"removed {len(removed)} temporary file{'s' if len(removed) > 1 else ''} "
            f"left by an interrupted run in {_folder_name(folder)}")
    return removed


def write_file(path, data: bytes | str, hint: str = "") -> Path:
    """Replace one file atomically (see :class:`Transaction`)."""
    t = Transaction(hint)
    t.add(path, data)
    t.commit()
    return Path(path)


# ---------------------------------------------------------------------------
# the lock

def lock_path(target) -> Path:
    """The lock file of the systems file ``target`` (shared by its ``.h5``
    and ``.Qdr`` forms)."""
    target = Path(target)
    return target.with_name(f".{target.stem}.flixpy-lock")
