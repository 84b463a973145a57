"""Ctrl-C, SIGTERM and long runs (issue 23, item 12).

- Every command exits 130 on Ctrl-C (click turned the KeyboardInterrupt into Abort,
  which the CLI reported as "aborted", exit 1: the status of a failed requirement).
- A dispersion run interrupted by a real SIGINT (then, resumed, by a SIGTERM) keeps its
  finished cases in the results file, readable and marked incomplete; ``--resume`` runs
  only the missing cases and the file it leaves is the same file, byte for byte, as an
  uninterrupted run with the same seed.
- ``--resume`` refuses, in one line, a results file of another input, seed or case count.
- The time left comes from the recent rate, not from the average since the start.
"""

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import T82_INP
from flixpy.analysis.dispersion_results import read_results
from flixpy.cli import COMMANDS, cli, main
from flixpy.cli_dispersions import Progress, RecentRate
from flixpy.dispersion.engine import load_job
from flixpy.dispersion.executors import LocalExecutor
from flixpy.dispersion.run import run
from flixpy.errors import FlixpyError

ROOT = Path(__file__).resolve().parents[1]

T82_CASES = """DISPERSION ANALYSIS ........
Sixteen Cases at T=82 sec
Input File          : {inp}
System to Analyse   : Open-Loop System at T=82 sec
Number of Cases     : 1705
Base Seed           : 4082
Frequency Points    : 1000
flight vehicle  Cm_alfa              : normal 3sigma 20% truncated at 3 sigma
flight vehicle  Xcg                  : uniform -0.5 +0.5
modal data      mode 2 frequency     : normal 3sigma 10% truncated at 3 sigma
actuator        bandwidth            : uniform -10% +10%
transfer functions 'Flight Control System at T=82 sec' gain Km_q : uniform -10% +10%
"""


# --------------------------------------------------------------------- exit 130
@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_ctrl_c_exits_130_for_every_command(name, monkeypatch, capsys):
    """Ctrl-C while a command runs (here: as its arguments are read, inside click's
    main, where click turns it into Abort) exits 130 with 'interrupted'."""
    command = cli.get_command(None, name)

    def interrupted(ctx, args):
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "parse_args", interrupted)
    with pytest.raises(SystemExit) as e:
        main([name])
    assert e.value.code == 130
    err = capsys.readouterr().err
    assert "flixpy: interrupted" in err and "aborted" not in err


# ------------------------------------------------------------------------ ETA
def test_the_time_left_follows_the_recent_rate():
    """The first result came after 60 s (workers starting, a slow first case), then one
    every 0.1 s: after 21 results the time left is the remaining cases at 10 per second
    (the average since the start, 21 in 62 s, gave 82m52s for 1684 cases left)."""
    rate = RecentRate(window=50)
    rate.add(1, 60.0)
    assert rate.rate == 0.0 and rate.left(1, 1705) == float("inf")      # not known yet
    for done in range(2, 22):
        rate.add(done, 60.0 + 0.1 * (done - 1))
    assert rate.rate == pytest.approx(10.0)
    assert rate.left(21, 1705) == pytest.approx(168.4)
    # then the machine gets busier: one per second; 50 results later only that rate counts
    for i in range(1, 61):
        rate.add(21 + i, 62.0 + i)
    assert rate.rate == pytest.approx(1.0)
    assert rate.left(81, 1705) == pytest.approx(1624.0)


def test_the_progress_line_shows_the_recent_eta():
    clock = iter([60.0] + [60.0 + 0.1 * i for i in range(1, 21)])
    lines = []

    class Stream:
        def write(self, text):
            lines.append(text)

        def flush(self):
            pass

    p = Progress(1705, stream=Stream(), clock=lambda: next(clock))
    p(1, 1705)
    assert "ETA -" in p.line(1)                          # one result: no rate yet
    for done in range(2, 22):
        p(done, 1705)
    assert p.line(21).endswith("10.00 cases/s, ETA 2m48s"), p.line(21)


# ------------------------------------------------------------- in-process runs
@pytest.fixture
def loop_job(tmp_path):
    from test_dispersion_closed_form import DISPERSION as GAIN, LOOP

    (tmp_path / "loop.Inp").write_text(LOOP)
    (tmp_path / "gain.Inp").write_text(GAIN.format(n=40))
    return tmp_path, load_job(tmp_path / "gain.Inp")


def _interrupt_after(n):
    def progress(done, total):
        if done >= n:
            raise KeyboardInterrupt
    return progress


def test_an_interrupted_run_keeps_its_cases_and_a_resumed_one_completes_them(loop_job):
    """Interrupted after 7 cases: the file holds them (the rest not done, complete False),
    readable; resumed, interrupted again after 10 more; resumed to the end: the same bytes
    as an uninterrupted run (the fast closed-form loop; the CLI test below does it with
    T82 and real signals)."""
    d, j = loop_job
    with LocalExecutor(2) as ex:
        run(j, d / "full.h5", ex)
    notes = []
    with LocalExecutor(2) as ex:
        with pytest.raises(KeyboardInterrupt):
            run(j, d / "part.h5", ex, progress=_interrupt_after(7), notice=notes.append)
    assert any("finished cases of 40 are kept" in n for n in notes), notes
    part = read_results(d / "part.h5")
    n_done = int(part.done.sum())
    assert 7 <= n_done < 40 and not part.meta["complete"]
    assert part.meta["cases_run"] == n_done
    full = read_results(d / "full.h5")
    rows = part.done
    assert np.array_equal(part.margins[rows], full.margins[rows], equal_nan=True)
    from flixpy.analysis.dispersion_plots import report_section
    (d / "full.h5").rename(d / "full.h5.kept")                      # the report: part.h5 only
    page = report_section(d)
    (d / "full.h5.kept").rename(d / "full.h5")
    assert f"<b>Incomplete</b>: an interrupted run, {n_done} of 40 cases" in page
    assert f"{n_done} cases (" in page                               # its statistics
    with LocalExecutor(2) as ex:
        with pytest.raises(KeyboardInterrupt):
            run(j, d / "part.h5", ex, resume=True, progress=_interrupt_after(n_done + 10))
    assert n_done + 10 <= int(read_results(d / "part.h5").done.sum()) < 40
    ran = []
    with LocalExecutor(2) as ex:
        stats = run(j, d / "part.h5", ex, resume=True, progress=lambda done, total: ran.append(done))
    assert stats.kept >= n_done + 10 and stats.kept + stats.cases == 40 and ran[-1] == 40
    assert (d / "part.h5").read_bytes() == (d / "full.h5").read_bytes()


def test_an_interrupt_before_any_case_leaves_the_previous_file(loop_job):
    d, j = loop_job
    (d / "r.h5").write_bytes(b"previous results")

    class Interrupts(LocalExecutor):
        def start(self, fn, job):
            raise KeyboardInterrupt

    with Interrupts(1) as ex, pytest.raises(KeyboardInterrupt):
        run(j, d / "r.h5", ex)
    assert (d / "r.h5").read_bytes() == b"previous results"
    assert sorted(p.name for p in d.iterdir()) == ["gain.Inp", "loop.Inp", "r.h5"]   # no temps


def test_resume_refuses_the_results_of_another_run(loop_job, tmp_path):
    """Another seed, another case count, another input file's contents: one line naming
    the file and what differs; the file is unchanged."""
    d, j = loop_job
    with LocalExecutor(1) as ex, pytest.raises(KeyboardInterrupt):
        run(j, d / "part.h5", ex, progress=_interrupt_after(3))
    before = (d / "part.h5").read_bytes()
    def refused(other, why):
        with LocalExecutor(1) as ex, pytest.raises(FlixpyError) as e:
            run(other, d / "part.h5", ex, resume=True, hint=" (HINT)")
        msg = str(e.value)
        assert "\n" not in msg and msg.startswith(f"{d / 'part.h5'}: cannot resume: {why}"), msg
        assert msg.endswith("another run (HINT)"), msg
        assert (d / "part.h5").read_bytes() == before

    refused(load_job(d / "gain.Inp", seed=12), "the seed is 11 in the file, 12 now")
    refused(load_job(d / "gain.Inp", n_cases=41), "the number of cases is 40 in the file, 41 now")
    (d / "loop.Inp").write_text((d / "loop.Inp").read_text().replace("-2.0   Kloop", "-2.5   Kloop"))
    refused(load_job(d / "gain.Inp"), "the input file's contents differs")


# ------------------------------------------------------------ the CLI, signals
def _start(args, cwd):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("FLIXPY_DEBUG", None)
    return subprocess.Popen([sys.executable, "-m", "flixpy", "dispersions", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _signal_after(proc, done, sig, timeout=300):
    """Send ``sig`` once stderr's progress shows ``done`` cases or more; the process's
    exit status and its stderr."""
    lines, seen = [], threading.Event()

    def read():
        for line in proc.stderr:
            lines.append(line)
            if " cases (" in line and int(line.split("/")[0].split()[-1]) >= done:
                seen.set()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    assert seen.wait(timeout), "".join(lines)
    proc.send_signal(sig)
    proc.stdout.read()
    rc = proc.wait(timeout)
    reader.join(timeout)
    return rc, "".join(lines)


def _h5_contents(path):
    """Every attribute and dataset of a HDF5 file, by path."""
    out = {}
    with h5py.File(path, "r") as f:
        out["/"] = {k: np.asarray(v).tolist() for k, v in f.attrs.items()}

        def visit(name, obj):
            out[name + "@"] = {k: np.asarray(v).tolist() for k, v in obj.attrs.items()}
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]
        f.visititems(visit)
    return out


def test_sigint_keeps_the_finished_cases_and_resume_gives_the_uninterrupted_file(tmp_path):
    """A real SIGINT to `python -m flixpy dispersions ... --cases 16` after 3 cases:
    exit 130, the results file holds the finished cases (marked incomplete); --resume,
    stopped by SIGTERM after 3 more (exit 143, more cases kept); --resume again to the
    end: the results file is the same, byte for byte, as an uninterrupted run's."""
    shutil.copy(T82_INP, tmp_path / T82_INP.name)
    (tmp_path / "t82.Inp").write_text(T82_CASES.format(inp=T82_INP.name))
    args = ["t82.Inp", "--cases", "16", "--workers", "2", "--no-plots"]

    full = _start(args + ["-o", "full.h5"], tmp_path)
    out, err = full.communicate(timeout=600)
    assert full.returncode == 0, err

    rc, err = _signal_after(_start(args + ["-o", "r.h5"], tmp_path), 3, signal.SIGINT)
    assert rc == 130, err
    assert "flixpy: interrupted" in err and "Traceback" not in err, err
    assert "--resume" in err
    part = read_results(tmp_path / "r.h5")
    first = int(part.done.sum()) // 3
    assert 3 <= first < 16 and not part.meta["complete"] and part.meta["cases_run"] == first
    ref = read_results(tmp_path / "full.h5")
    assert np.array_equal(part.margins[part.done], ref.margins[part.done], equal_nan=True)
    assert np.isnan(part.margins[~part.done]).all()

    rc, err = _signal_after(_start(args + ["-o", "r.h5", "--resume"], tmp_path), first + 3,
                            signal.SIGTERM)
    assert rc == 143, err
    assert "flixpy: terminated" in err and "Traceback" not in err, err
    second = int(read_results(tmp_path / "r.h5").done.sum()) // 3
    assert first + 3 <= second, err

    last = _start(args + ["-o", "r.h5", "--resume"], tmp_path)
    out, err = last.communicate(timeout=600)
    assert last.returncode == 0, err
    assert f"{second} cases kept" in err, err
    a, b = _h5_contents(tmp_path / "r.h5"), _h5_contents(tmp_path / "full.h5")
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], np.ndarray):
            assert a[key].dtype == b[key].dtype and np.array_equal(
                a[key], b[key], equal_nan=a[key].dtype.kind == "f"), key
        else:
            assert a[key] == b[key], key
    assert a["/"]["complete"] is True and a["/"]["cases_run"] == 16
    assert (tmp_path / "r.h5").read_bytes() == (tmp_path / "full.h5").read_bytes()

    # another seed: refused in one line, the file untouched
    before = (tmp_path / "r.h5").read_bytes()
    p = _start(args + ["-o", "r.h5", "--resume", "--seed", "7"], tmp_path)
    out, err = p.communicate(timeout=600)
    assert p.returncode == 1
    assert err.strip().splitlines()[-1].startswith(
        "flixpy: error: r.h5: cannot resume: the seed is 4082 in the file, 7 now"), err
    assert len([ln for ln in err.splitlines() if "error" in ln]) == 1
    assert (tmp_path / "r.h5").read_bytes() == before


def test_ctrl_c_while_the_local_workers_start_kills_none_of_them(capfd):
    """Ctrl-C reaches the whole process group, the workers too.  A worker still importing
    flixpy (before its initializer ignores SIGINT) died with a KeyboardInterrupt traceback
    on the terminal ('flixpy dispersions' interrupted in its first seconds).  Workers now
    start with SIGINT blocked: SIGINTs sent to them from their first moment on change
    nothing, the case gives its result, and nothing is printed."""
    with LocalExecutor(2) as ex:
        ex.start(divmod, 7)
        fut = ex.submit(3)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and not fut.done():
            for pid in ex.worker_pids():
                try:
                    os.kill(pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
            time.sleep(0.005)
        assert fut.result(timeout=60) == (2, 1)
    err = capfd.readouterr().err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
