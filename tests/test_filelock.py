"""flixpy.filelock: the run lock on any OS (issue 21, "Any OS").

The lock imported ``fcntl`` unguarded, so flixpy could not run where there is
no ``fcntl`` (Windows).  The ``msvcrt`` backend cannot run on Linux; what can
is the portable ``exclusive`` fallback (an ``O_EXCL`` lock file), which
these tests hold to the same semantics as ``fcntl``, in this process and in
subprocesses where ``fcntl`` is hidden (``sys.modules['fcntl'] = None`` in a
``sitecustomize``), as on a Python without it."""

import json
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import pytest

from conftest import ROOT, T82_INP
from flixpy.errors import FlixpyError
from flixpy.filelock import STALE_EMPTY_S, FileLock, default_backend
from flixpy.transaction import lock_path

HOSTS = ["fcntl", "exclusive"]          # the backends this OS can run


def _hidden_fcntl_env(tmp_path: Path) -> dict:
    site = tmp_path / "no_fcntl"
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text("import sys\nsys.modules['fcntl'] = None\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), str(ROOT)])
    return env


def _copy_example(folder: Path) -> Path:
    folder.mkdir()
    shutil.copy(T82_INP, folder / T82_INP.name)
    return folder / T82_INP.name


def test_the_default_backend_is_fcntl_here_and_exclusive_without_it(tmp_path):
    assert default_backend() == "fcntl"
    out = subprocess.run([sys.executable, "-c",
                          "import flixpy.filelock as f; print(f.default_backend())"],
                         env=_hidden_fcntl_env(tmp_path), capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "exclusive"


def test_flixpy_run_passes_with_fcntl_hidden(tmp_path):
    """The run writes the same systems file as a run with fcntl, and leaves
    no lock file."""
    hidden = _copy_example(tmp_path / "hidden")
    normal = _copy_example(tmp_path / "normal")
    env = _hidden_fcntl_env(tmp_path)
    r = subprocess.run([sys.executable, "-m", "flixpy", "run", str(hidden)], env=env,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "internal error" not in r.stderr
    subprocess.run([sys.executable, "-m", "flixpy", "run", str(normal)], check=True,
                   env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True)
    qdr = hidden.with_suffix(".Qdr").read_bytes()
    assert len(qdr) > 100_000 and qdr == normal.with_suffix(".Qdr").read_bytes()
    assert not lock_path(hidden.with_suffix(".h5")).exists()


_HOLDER = """
import sys
from flixpy.filelock import FileLock, default_backend
from flixpy.transaction import lock_path
assert default_backend() == "exclusive"
with FileLock(lock_path(sys.argv[1]), "T82"):
    print("held", flush=True)
    sys.stdin.readline()            # until the test says the run is waiting
"""


def test_a_second_run_waits_and_says_who_is_writing_with_fcntl_hidden(tmp_path):
    inp = _copy_example(tmp_path / "t82")
    env = _hidden_fcntl_env(tmp_path)
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(inp.with_suffix(".h5"))],
                              env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    guard = threading.Timer(60, holder.kill)    # a run that never says it waits: no hang
    guard.start()
    try:
        assert holder.stdout.readline().strip() == "held"
        run = subprocess.Popen([sys.executable, "-m", "flixpy", "run", str(inp)], env=env,
                               stderr=subprocess.PIPE, text=True)
        waiting = run.stderr.readline()     # before any work: the lock comes first
        time.sleep(0.5)
        assert run.poll() is None and not inp.with_suffix(".Qdr").exists()
        holder.stdin.write("go\n")
        holder.stdin.flush()
        rest = run.stderr.read()
        assert run.wait(120) == 0, waiting + rest
    finally:
        guard.cancel()
        holder.kill()
        holder.wait(30)
    assert waiting.startswith(
        f"Space_Plane_T82.h5, Space_Plane_T82.Qdr: waiting for another flixpy process "
        f"to finish writing it (pid {holder.pid} on {socket.gethostname()}, "), waiting
    assert inp.with_suffix(".Qdr").stat().st_size > 100_000
    assert not lock_path(inp.with_suffix(".h5")).exists()


@pytest.mark.parametrize("backend", HOSTS)
def test_lock_waits_says_who_and_deletes_its_file(tmp_path, backend):
    path = lock_path(tmp_path / "T20.h5")
    said, got = [], threading.Event()
    first = FileLock(path, "T20.h5", backend=backend)
    first.acquire()
    info = json.loads(path.read_text())
    assert info["pid"] == os.getpid() and info["host"] == socket.gethostname()

    def second():
        with FileLock(path, "T20.h5", log=said.append, backend=backend):
            got.set()

    th = threading.Thread(target=second)
    th.start()
    time.sleep(0.3)
    assert not got.is_set()
    assert len(said) == 1 and said[0].startswith(
        f"T20.h5: waiting for another flixpy process to finish writing it (pid {os.getpid()} on ")
    first.release()
    th.join(5)
    assert got.is_set() and not path.exists()


@pytest.mark.parametrize("backend", HOSTS)
def test_lock_timeout_names_the_holder(tmp_path, backend):
    path = lock_path(tmp_path / "T20.h5")
    with FileLock(path, "T20.h5", backend=backend):
        with pytest.raises(FlixpyError) as info:
            FileLock(path, "T20.h5", timeout=0.2, backend=backend).acquire()
    assert str(info.value).startswith(
        f"T20.h5: another flixpy process is writing it (pid {os.getpid()} on ")


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_exclusive_lock_left_by_a_dead_process_is_taken(tmp_path):
    """A killed holder leaves its lock file (no kernel lock to drop): its pid
    is gone, so the next process takes the lock at once."""
    path = lock_path(tmp_path / "T20.h5")
    path.write_text(json.dumps({"pid": _dead_pid(), "host": socket.gethostname(),
                                "command": "flixpy run", "since": "2026-01-01 00:00:00"}))
    with FileLock(path, "T20.h5", timeout=1, backend="exclusive"):
        assert json.loads(path.read_text())["pid"] == os.getpid()
    assert not path.exists() and list(tmp_path.iterdir()) == []


def test_exclusive_lock_of_a_live_or_unknown_holder_is_kept(tmp_path):
    """Another host's lock, and a fresh one with no details yet, are waited
    for, not broken; an old one with no details is taken."""
    path = lock_path(tmp_path / "T20.h5")
    path.write_text(json.dumps({"pid": _dead_pid(), "host": "elsewhere.invalid",
                                "command": "flixpy run", "since": "2026-01-01 00:00:00"}))
    with pytest.raises(FlixpyError, match=r"\(pid [0-9]+ on elsewhere\.invalid, 'flixpy run'"):
        FileLock(path, "T20.h5", timeout=0.2, backend="exclusive").acquire()
    path.write_text("")
    with pytest.raises(FlixpyError, match="its details are not written yet"):
        FileLock(path, "T20.h5", timeout=0.2, backend="exclusive").acquire()
    old = time.time() - STALE_EMPTY_S - 5
    os.utime(path, (old, old))
    with FileLock(path, "T20.h5", timeout=1, backend="exclusive"):
        pass
    assert not path.exists()



def test_a_commit_over_an_existing_file_needs_no_posix_only_call(tmp_path, monkeypatch):
    """Windows' ``os`` has no fchmod/fchown/geteuid/statvfs: replacing a file
    (every rerun does) and the read-only-folder check must not need them."""
    from flixpy.transaction import check_folder, write_file

    target = tmp_path / "T20.Qdr"
    target.write_text("old")
    for name in ("fchmod", "fchown", "geteuid", "getegid", "statvfs"):
        monkeypatch.delattr(os, name, raising=False)
    write_file(target, "new")
    assert target.read_text() == "new"
    folder = tmp_path / "ro"
    folder.mkdir()
    monkeypatch.setattr(os, "access", lambda *a, **k: False)
    with pytest.raises(FlixpyError, match="folder is not writable"):
        check_folder(folder)


def test_on_windows_a_pid_is_never_probed_with_os_kill(monkeypatch):
    """``os.kill(pid, 0)`` terminates the process on Windows: the stale-file
    checks ask OpenProcess there instead."""
    import flixpy.transaction as tr

    asked = []
    windows_os = types.SimpleNamespace(name="nt", getpid=os.getpid,
                                       kill=lambda *a: pytest.fail("os.kill called on Windows"))
    monkeypatch.setattr(tr, "os", windows_os)          # only the module's view of os
    monkeypatch.setattr(tr, "windows_pid_alive", lambda pid: asked.append(pid) or False)
    assert tr._pid_alive(os.getpid() + 1) is False and asked == [os.getpid() + 1]
