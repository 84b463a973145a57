"""A failed or killed run changes nothing it should not (issue 13, "Tests
that prove it"): kills at random times and at every file-system call of a
run, a full disk at every write, output paths that are folders, failing
Matlab exports, two runs of one file at once.

After every trial the run's seven outputs (Design_T20.h5, .Qdr, three
m-files, two .mat files) are all old or all new -- or, if the kill fell
between the renames of the commit, a journal is present and the next run
completes it -- and after the next run no temporary file is left.
``tools/kill_trials.py`` runs hundreds of kills of real ``flixpy run``
processes the same way.
"""

import errno
import os
import random
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from cli_helper import run_cli
from fault_helper import (OUTPUTS, cli_in_child, count_calls, killed_at, next_run_completes,
                          os_error_at, prepare, run_states, snapshot, state, temps)
from flixpy.errors import FlixpyError
from flixpy.runner import run_file
from flixpy.transaction import FileLock, journal_path, lock_path



def _quiet(msg):
    pass


@pytest.fixture(scope="module")
def states(tmp_path_factory):
    return run_states(tmp_path_factory.mktemp("fault"))


def _fork_run(inp):
    pid = os.fork()
    if pid == 0:   # pragma: no cover - child
        try:
            run_file(inp, log=_quiet)
        finally:
            os._exit(0)
    return pid


def test_kills_at_random_times(states, tmp_path):
    """SIGKILL a running 'run' (a forked process) at a random moment, 20
    times: half anywhere in the run, half near its commit."""
    old, new = states
    folder = tmp_path / "w"
    # calibrate: how long a run takes, and when its commit starts
    inp = prepare(folder, old)
    t0 = time.monotonic()
    pid = _fork_run(inp)
    os.waitpid(pid, 0)
    total = time.monotonic() - t0
    rng = random.Random(13)
    outcomes = {"old": 0, "new": 0, "torn": 0}
    for trial in range(20):
        inp = prepare(folder, old)
        delay = rng.uniform(0, total) if trial % 2 == 0 else rng.uniform(0.7 * total, 1.05 * total)
        pid = _fork_run(inp)
        time.sleep(delay)
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        outcomes[state(folder, old, new)] += 1
        next_run_completes(folder, new)
    assert sum(outcomes.values()) == 20
    print("kills at random times:", outcomes)


def test_kills_at_every_file_system_call(states, tmp_path):
    """SIGKILL at each os.write, os.fsync, os.replace and os.unlink of a run in
    turn (every point of the commit, the lock and the clean-up)."""
    old, new = states
    counts = count_calls(lambda: run_file(prepare(tmp_path / "count", old), log=_quiet),
                         ("write", "fsync", "replace", "unlink"))
    assert counts["replace"] == 8        # 7 outputs and the journal
    outcomes = {"old": 0, "new": 0, "torn": 0}
    folder = tmp_path / "w"
    for name, n in counts.items():
        for k in range(1, n + 1):
            inp = prepare(folder, old)
            assert killed_at(lambda: run_file(inp, log=_quiet), name, k), (name, k)
            outcomes[state(folder, old, new)] += 1
            next_run_completes(folder, new)
    # killed after the journal and 1..6 of the 7 output renames: a mixed set, completed
    # by the next run (killed after the journal but before any output rename: all old)
    assert outcomes["torn"] == 6
    assert sum(outcomes.values()) == sum(counts.values())
    print("kills at every call:", counts, outcomes)


def test_disk_full_at_every_write(states, tmp_path):
    """ENOSPC from each os.write and os.fsync of a run in turn: before the
    renames the run fails with one line and every previous file is
    byte-identical; after them (folder syncs) the outputs are all new."""
    old, new = states
    counts = count_calls(lambda: run_file(prepare(tmp_path / "count", old), log=_quiet),
                         ("write", "fsync"))
    folder = tmp_path / "w"
    refused = completed = 0
    for name, n in counts.items():
        for k in range(1, n + 1):
            inp = prepare(folder, old)
            before = snapshot(folder)
            try:
                with os_error_at(name, k, errno.ENOSPC):
                    run_file(inp, log=_quiet)
                completed += 1
                ok = state(folder, old, new) == "new"
            except FlixpyError as e:
                refused += 1
                assert "no space left on device; nothing was changed" in str(e), str(e)
                ok = snapshot(folder) == before
            assert ok, (name, k)
            assert temps(folder) == [] and not lock_path(folder / "Design_T20.h5").exists()
    # the lock's note, 7 outputs and the journal are written and synced before the renames
    assert refused == 1 + 2 * 8, (refused, completed, counts)
    print(f"disk full: {refused} refused, {completed} completed of {sum(counts.values())}")


def _mount_tmpfs(folder: Path, size: str) -> bool:
    folder.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                       capture_output=True)
    return r.returncode == 0


def test_disk_full_on_a_real_small_file_system(states, tmp_path):
    """Where the machine allows it (root, tmpfs): a 600 KiB file system filled
    to 13 levels before the run.  Each run succeeds or fails with one line,
    never a crash; a failed run leaves every file byte-identical."""
    old, new = states
    mnt = tmp_path / "mnt"
    if not _mount_tmpfs(mnt, "600k"):
        pytest.skip("cannot mount a tmpfs here; test_disk_full_at_every_write covers ENOSPC")
    try:
        results = []
        for level in range(13):
            folder = mnt / "w"
            shutil.rmtree(folder, ignore_errors=True)
            for f in mnt.iterdir():
                f.unlink()
            inp = prepare(folder, old)
            free = os.statvfs(mnt).f_bavail * os.statvfs(mnt).f_frsize
            fill = max(0, free - level * 40 * 1024)
            with open(mnt / "filler", "wb") as fh:
                try:
                    fh.write(b"\0" * fill)
                except OSError:
                    pass
            before = snapshot(folder)
            # a child process: a crash (the segfaults inside HDF5 of issue 13) would show
            code, err = cli_in_child(["run", "-q", inp], drop_root=False)
            assert code in (0, 1), err
            assert "internal error" not in err and "Traceback" not in err
            if code == 1:
                assert snapshot(folder) == before
                assert "no space left on device; nothing was changed" in err, err
            else:
                assert state(folder, old, new) == "new"
            assert temps(folder) == []
            results.append(code)
        assert 0 in results and 1 in results, results
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


@pytest.mark.parametrize("blocked", ["Design_T20.Qdr", "Design_T20.h5", "plant_t20.m", "Kpr_t20.mat"])
def test_an_output_path_that_is_a_folder_changes_nothing(capsys, states, tmp_path, blocked):
    old, new = states
    inp = prepare(tmp_path, old)
    (tmp_path / blocked).unlink()
    (tmp_path / blocked).mkdir()
    before = snapshot(tmp_path)
    code, out, err = run_cli(capsys, "run", inp)
    assert code == 1
    assert err.splitlines()[-2] == (f"flixpy: error: {tmp_path / blocked}: is a folder; cannot "
                                    "write a file there (use --systems FILE and --out-dir FOLDER "
                                    "to write elsewhere)")
    assert snapshot(tmp_path) == before
    assert temps(tmp_path) == [] and not journal_path(tmp_path / "Design_T20.h5").exists()


def test_a_failing_matlab_export_changes_nothing(capsys, states, tmp_path):
    """The Matlab folder exists but cannot be written: found before the work."""
    old, new = states
    inp = prepare(tmp_path / "w", old)
    before = snapshot(tmp_path / "w")
    out_dir = tmp_path / "matlab"
    out_dir.write_text("a file where the folder should be")
    code, out, err = run_cli(capsys, "run", inp, "--out-dir", out_dir)
    assert code == 2 or code == 1
    assert snapshot(tmp_path / "w") == before
    # and 'flixpy export' writes all its files or none
    sysfile = tmp_path / "w" / "Design_T20.h5"
    dest = tmp_path / "exp"
    dest.mkdir()
    (dest / "Pitch_Design_Model.m").mkdir()
    code, out, err = run_cli(capsys, "export", sysfile, "Design Model with TVC",
                             "Pitch Design Model", "Kq_t20", "-o", dest)
    assert code == 1 and "Pitch_Design_Model.m: is a folder" in err
    assert sorted(p.name for p in dest.iterdir()) == ["Pitch_Design_Model.m"]


def test_a_second_run_waits_and_says_who_holds_the_lock(states, tmp_path):
    old, new = states
    inp = prepare(tmp_path, old)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:   # pragma: no cover - child: another flixpy process writing T20
        with FileLock(lock_path(tmp_path / "Design_T20.h5"), "T20"):
            os.write(w, b"1")
            time.sleep(1.0)
        os._exit(0)
    os.read(r, 1)
    said = []
    t0 = time.monotonic()
    run_file(inp, log=said.append)
    waited = time.monotonic() - t0
    os.waitpid(pid, 0)
    assert waited > 0.7
    assert said[0].startswith("Design_T20.h5, Design_T20.Qdr: waiting for another flixpy process "
                              f"to finish writing it (pid {pid} on ")
    assert state(tmp_path, old, new) == "new"
    with FileLock(lock_path(tmp_path / "Design_T20.h5"), "T20"):
        with pytest.raises(FlixpyError) as info:
            run_file(inp, log=_quiet, lock_timeout=0.2)
    assert "another flixpy process is writing it" in str(info.value)


def test_two_runs_at_once_do_not_interleave(states, tmp_path):
    """Two real processes run the same file at the same moment; the outputs
    are one consistent set and nothing is left behind."""
    old, new = states
    inp = prepare(tmp_path, old)
    pids = [_fork_run(inp) for _ in range(2)]
    for pid in pids:
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0
    assert state(tmp_path, old, new) == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(OUTPUTS + ["Design_T20.Inp"])


@pytest.mark.parametrize("bad", ["header", "program"])
def test_a_journal_is_completed_before_a_bad_input_is_read(capsys, states, tmp_path, bad):
    """Issue 23 item 10: a run killed between the renames of its commit leaves a journal
    and a mixed set; the next run completes it first, even when its input now has an
    error (a line no dataset has, or a value a program refuses) -- then fails at that
    error, leaving the new outputs and no journal."""
    old, new = states
    folder = tmp_path / "w"
    inp = prepare(folder, old)
    # rename 1 puts the journal in place, renames 2..8 the outputs: killed at rename 4
    assert killed_at(lambda: run_file(inp, log=_quiet), "replace", 4)
    assert state(folder, old, new) == "torn"
    text = inp.read_text()
    if bad == "header":
        lines = text.split("\n")
        lines.insert(2, "NOT A KNOWN DATASET HEADER ........")
        line = 3
        inp.write_text("\n".join(lines))
        expected = f"flixpy: error: Design_T20.Inp:{line}: unknown dataset header"
    else:
        assert "Extract States : 3 4 7" in text
        inp.write_text(text.replace("Extract States : 3 4 7", "Extract States : 3 4 70"))
        expected = "flixpy: error: Design_T20.Inp:"
    code, out, err = run_cli(capsys, "run", inp)
    assert code == 1, err
    errors = [x for x in err.splitlines() if x.startswith("flixpy: error:")]
    assert len(errors) == 1 and errors[0].startswith(expected), err
    assert "completed the interrupted commit" in err
    assert not journal_path(folder / "Design_T20.h5").exists()
    assert state(folder, old, new) == "new"
    assert temps(folder) == []
    assert not lock_path(folder / "Design_T20.h5").exists()
