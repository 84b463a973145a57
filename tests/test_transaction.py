"""flixpy.transaction: staged outputs committed together, file modes kept,
clear errors for full disks, read-only and missing folders, recovery of a
killed commit, stale temporary files, the lock (issue 13 items 1-3 and 13,
issue 12 items 3-5)."""

import errno
import os
import stat
import threading
import time

import pytest

from fault_helper import (count_calls, in_child, killed_at, make_readonly, os_error_at,  # noqa: F401
                          public_tmp, snapshot)
from flixpy.errors import FlixpyError
from flixpy.transaction import (FileLock, Transaction, journal_path, lock_path, recover,
                                remove_stale_temps, write_file)


def _old_files(tmp_path):
    a, b, c = tmp_path / "T20.h5", tmp_path / "T20.Qdr", tmp_path / "plant.m"
    for p, text in ((a, b"old h5"), (b, b"old qdr"), (c, b"old m")):
        p.write_bytes(text)
    a.chmod(0o640)
    b.chmod(0o604)
    return a, b, c


def _transaction(a, b, c):
    t = Transaction(" (hint)")
    t.add(a, b"new h5" * 1000)
    t.add(b, "new qdr é")
    t.add(c, b"new m")
    return t


def test_commit_writes_all_and_keeps_modes(tmp_path):
    a, b, c = _old_files(tmp_path)
    _transaction(a, b, c).commit()
    assert a.read_bytes() == b"new h5" * 1000 and b.read_text("utf-8") == "new qdr é"
    assert stat.S_IMODE(a.stat().st_mode) == 0o640
    assert stat.S_IMODE(b.stat().st_mode) == 0o604
    assert sorted(p.name for p in tmp_path.iterdir()) == ["T20.Qdr", "T20.h5", "plant.m"]


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_new_files_get_the_umask_default(tmp_path, umask):
    old = os.umask(umask)
    try:
        write_file(tmp_path / "new.Qdr", b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "new.Qdr").stat().st_mode) == 0o666 & ~umask


def test_symlink_is_written_through(tmp_path):
    real = tmp_path / "shared" / "T20.Qdr"
    real.parent.mkdir()
    real.write_bytes(b"old")
    link = tmp_path / "T20.Qdr"
    link.symlink_to(real)
    write_file(link, b"new")
    assert link.is_symlink() and real.read_bytes() == b"new"


@pytest.mark.parametrize("which", [0, 1, 2])
def test_a_folder_in_the_way_changes_nothing(tmp_path, which):
    files = list(_old_files(tmp_path))
    files[which].unlink()
    files[which].mkdir()
    before = snapshot(tmp_path)
    with pytest.raises(FlixpyError) as info:
        _transaction(*files).commit()
    assert str(info.value) == f"{files[which]}: is a folder; cannot write a file there (hint)"
    assert snapshot(tmp_path) == before


def test_a_device_in_the_way_is_refused(tmp_path):
    fifo = tmp_path / "T20.Qdr"
    os.mkfifo(fifo)
    with pytest.raises(FlixpyError) as info:
        write_file(fifo, b"x")
    assert str(info.value) == (f"{fifo}: not a regular file (a FIFO); flixpy writes only "
                               "regular files")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_missing_folder_is_not_created(tmp_path):
    target = tmp_path / "nonexistent" / "x.csv"
    with pytest.raises(FlixpyError) as info:
        write_file(target, b"x")
    assert str(info.value) == (f"{target.parent}: no such folder (flixpy creates only the "
                               "files you name)")
    assert not target.parent.exists()


def test_disk_full_at_every_write_changes_nothing(tmp_path):
    """ENOSPC from each os.write and each os.fsync in turn (the HDF5 file is
    bytes by then: a full disk is an ordinary OSError).  Before the renames
    the commit fails and changes nothing; the folder syncs after the renames
    cannot undo them, and the outputs are then all new."""
    scratch = tmp_path / "count"
    scratch.mkdir()
    counts = count_calls(lambda: _transaction(*_old_files(scratch)).commit(), ("write", "fsync"))
    new = snapshot(scratch)
    assert counts["write"] >= 4 and counts["fsync"] >= 4   # 3 files and the journal
    outcomes = {"refused": 0, "all new": 0}
    for name, n in counts.items():
        for k in range(1, n + 1):
            folder = tmp_path / f"{name}{k}"
            folder.mkdir()
            files = _old_files(folder)
            before = snapshot(folder)
            try:
                with os_error_at(name, k, errno.ENOSPC):
                    _transaction(*files).commit()
                outcome = "all new"
            except FlixpyError as e:
                outcome = "refused"
                assert "cannot write: no space left on device; nothing was changed" in str(e)
            assert snapshot(folder) == (before if outcome == "refused" else new), (name, k)
            outcomes[outcome] += 1
    # 4 file writes and 4 file syncs (3 outputs, the journal) come before the renames
    assert outcomes["refused"] == 8 and sum(outcomes.values()) == sum(counts.values())


def test_readonly_folder(public_tmp):
    """Mode 0555; as root (whom permissions do not stop) the commit runs in a
    child process as 'nobody'."""
    folder = public_tmp / "ro"
    folder.mkdir()
    a, b, c = _old_files(folder)
    make_readonly(folder)
    before = snapshot(folder)
    code, msg = in_child(lambda: _transaction(a, b, c).commit())
    assert (code, msg) == (1, f"{folder}: folder is not writable (Permission denied) (hint)")
    assert snapshot(folder) == before


def test_readonly_file_system(tmp_path, monkeypatch):
    """EROFS (a read-only mount) as the OS reports it."""
    a, b, c = _old_files(tmp_path)
    before = snapshot(tmp_path)
    real = os.open

    def erofs(path, flags, *a, **k):
        if flags & os.O_CREAT:
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return real(path, flags, *a, **k)

    monkeypatch.setattr(os, "open", erofs)
    with pytest.raises(FlixpyError) as info:
        _transaction(a, b, c).commit()
    assert str(info.value) == f"{tmp_path}: folder is not writable (Read-only file system) (hint)"
    monkeypatch.undo()
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("k", [1, 2, 3])
def test_killed_between_renames_is_completed_by_recover(tmp_path, k):
    a, b, c = _old_files(tmp_path)
    # rename 1 puts the journal in place; killed before rename k + 1
    assert killed_at(lambda: _transaction(a, b, c).commit(), "replace", k + 1)
    journal = journal_path(a)
    assert journal.exists()
    got = [p.read_bytes()[:5] for p in (a, b, c)]
    assert got == [b"new h", b"new q", b"new m"][:k - 1] + [b"old h", b"old q", b"old m"][k - 1:]
    done = recover(journal)
    assert len(done) == 4 - k
    assert (a.read_bytes(), b.read_text(), c.read_bytes()) == (b"new h5" * 1000, "new qdr é", b"new m")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["T20.Qdr", "T20.h5", "plant.m"]
    assert stat.S_IMODE(a.stat().st_mode) == 0o640


@pytest.mark.parametrize("name,k", [("fsync", 1), ("fsync", 3), ("write", 2), ("write", 4)])
def test_killed_before_the_journal_leaves_old_files_and_stale_temps(tmp_path, name, k):
    a, b, c = _old_files(tmp_path)
    before = snapshot(tmp_path)
    assert killed_at(lambda: _transaction(a, b, c).commit(), name, k)
    left = {p.name for p in tmp_path.iterdir()} - {"T20.h5", "T20.Qdr", "plant.m"}
    assert left and all(n.endswith(".tmp") and ".flixpy-" in n for n in left)
    assert recover(journal_path(a)) == []
    removed = remove_stale_temps(tmp_path)
    assert {p.name for p in removed} == left
    assert snapshot(tmp_path) == before


def test_only_flixpys_own_stale_temps_are_removed(tmp_path):
    names = [".T20.h5.flixpy-4206649-0123abcd.tmp",     # dead pid: removed
             f".T20.h5.flixpy-{os.getpid()}-0123abcd.tmp",  # this process: kept
             "T20.h5.k3j_x9a2.tmp",                    # flixpy 0.1's pattern, named: removed
             "other.h5.k3j_x9a2.tmp",                  # 0.1 pattern, another name: kept
             "notes.tmp", ".T20.h5.flixpy-abc.tmp", "T20.h5"]
    for n in names:
        (tmp_path / n).write_text("x")
    removed = remove_stale_temps(tmp_path, ["T20.h5"])
    assert sorted(p.name for p in removed) == sorted([names[0], names[2]])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(set(names) - {names[0], names[2]})


def test_lock_waits_and_says_who_holds_it(tmp_path):
    target = tmp_path / "T20.h5"
    said = []
    first = FileLock(lock_path(target), "T20.h5")
    first.acquire()
    assert lock_path(target).name == ".T20.flixpy-lock"
    got = threading.Event()

    def second():
        with FileLock(lock_path(target), "T20.h5", log=said.append):
            got.set()

    th = threading.Thread(target=second)
    th.start()
    time.sleep(0.3)
    assert not got.is_set()
    assert len(said) == 1 and said[0].startswith(
        f"T20.h5: waiting for another flixpy process to finish writing it (pid {os.getpid()} on ")
    first.release()
    th.join(5)
    assert got.is_set()
    assert not lock_path(target).exists()


def test_lock_timeout_names_the_holder(tmp_path):
    target = tmp_path / "T20.h5"
    with FileLock(lock_path(target), "T20.h5"):
        with pytest.raises(FlixpyError) as info:
            FileLock(lock_path(target), "T20.h5", timeout=0.2).acquire()
    msg = str(info.value)
    assert msg.startswith(f"T20.h5: another flixpy process is writing it (pid {os.getpid()} on ")
    assert msg.endswith("gave up after 0 s")


def test_lock_across_processes(tmp_path):
    target = tmp_path / "T20.h5"
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:   # pragma: no cover - child
        lk = FileLock(lock_path(target), "T20.h5")
        lk.acquire()
        os.write(w, b"1")
        time.sleep(0.5)
        lk.release()
        os._exit(0)
    os.read(r, 1)
    t0 = time.monotonic()
    with FileLock(lock_path(target), "T20.h5"):
        waited = time.monotonic() - t0
    os.waitpid(pid, 0)
    assert waited > 0.3


def test_the_next_commit_of_the_same_files_completes_a_killed_one(tmp_path):
    """Without a run (e.g. 'flixpy export'), the next commit that writes the
    same files completes the dead process's journal and removes its temps."""
    a, b, c = _old_files(tmp_path)
    assert killed_at(lambda: _transaction(a, b, c).commit(), "replace", 3)
    assert journal_path(a).exists()
    t = Transaction()
    for p in (a, b, c):
        t.add(p, b"third " + p.name.encode())
    t.commit()
    assert [p.read_bytes() for p in (a, b, c)] == [b"third T20.h5", b"third T20.Qdr", b"third plant.m"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["T20.Qdr", "T20.h5", "plant.m"]


def test_a_journal_of_a_running_process_is_left_alone(tmp_path):
    a, b, c = _old_files(tmp_path)
    journal_path(a).write_text('{"flixpy-commit": 1, "pid": %d, "files": []}' % os.getppid())
    with pytest.raises(FlixpyError) as info:
        _transaction(a, b, c).commit()
    assert str(info.value) == (f"{journal_path(a)}: another flixpy process (pid {os.getppid()}) is "
                               "writing these files; try again when it has finished")
    assert a.read_bytes() == b"old h5"


def test_a_journal_naming_files_other_than_flixpys_temps_moves_nothing(tmp_path):
    """A journal planted by someone who may write the folder must not move a file of
    theirs over one of the user's (item 7's rule for what a run writes)."""
    work, home = tmp_path / "work", tmp_path / "home"
    work.mkdir()
    home.mkdir()
    (home / "startup.m").write_text("the user's own")
    (work / "evil").write_text("payload")
    (work / ".T20.h5.flixpy-1-0123abcd.tmp").write_text("payload")
    for files in ([["evil", "../home/startup.m"]],                           # not a temp file
                  [[".T20.h5.flixpy-1-0123abcd.tmp", "../home/startup.m"]],  # not its target
                  [[".T20.h5.flixpy-1-0123abcd.tmp", "../home/T20.h5"]]):    # not beside it
        journal = journal_path(work / "T20.h5")
        journal.write_text('{"flixpy-commit": 1, "pid": 1, "files": %s}' % str(files).replace("'", '"'))
        with pytest.raises(FlixpyError, match="damaged commit journal"):
            recover(journal)
        assert (home / "startup.m").read_text() == "the user's own"
        assert sorted(p.name for p in home.iterdir()) == ["startup.m"]
        assert (work / "evil").read_text() == "payload"


def test_a_fifo_in_place_of_the_journal_does_not_block(tmp_path):
    import signal

    a, b, c = _old_files(tmp_path)
    os.mkfifo(journal_path(a))

    def hang(*args):
        raise AssertionError("reading the journal blocked on a FIFO")

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(30)
    try:
        with pytest.raises(FlixpyError, match="not a regular file \\(a FIFO\\)"):
            recover(journal_path(a))
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert a.read_bytes() == b"old h5"
