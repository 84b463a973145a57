"""Running the datasets of an input file: Flixan's batch mode.

``run_file`` parses an ``.Inp`` file and executes, in order:

- the first BATCH MODE INSTRUCTIONS dataset, line by line; or
- the one dataset named by ``dataset=``; or
- when the file has no batch, every dataset in file order.

Each program stores what it makes in the systems file under its title
(systems) or name (matrices).  A batch run rebuilds the systems file from
scratch, keeping only the matrices named by ``Retain Matrix`` lines, which
are read from ``<input>.retained.Qdr`` when that file exists
(:func:`retained_path`), else from the existing systems file beside the
input (HDF5 ``.h5`` or text ``.Qdr``; the newer of the two when both exist).
A single-dataset run updates the existing systems file.

A run holds the systems file's lock (:class:`flixpy.transaction.FileLock`)
from before it reads the previous systems file until its outputs are in
place; a second run of the same file waits.  Before it reads its input, a
run completes the commit journal a killed run left (so a mixed set of
outputs never outlives the next run, whatever its input holds).  Nothing is written until every
step has succeeded: then the systems file in both forms and the Matlab files
of the ``To Matlab Format`` steps are committed as one transaction
(:class:`flixpy.transaction.Transaction`).  A failed run leaves every
previous output byte-for-byte intact; a killed one leaves either the old
outputs or a commit journal that the next run completes.

Every step is run by its program (:data:`flixpy.programs.PROGRAMS`) through
an :class:`Executor`.  :class:`Rebuilder` is the same run in memory, for
many rebuilds of one file with datasets replaced (sweeps, dispersions,
tuning): parsed once, each rebuild rerunning only the steps a replacement
affects, nothing read or written.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from . import datasets as ds
from .errors import FlixpyError, ProgramError, UnreadableFileError, did_you_mean, printable
from .inp import InputFile, normalize_title, parse_file
from .model import Matrix, System
from .programs import call_program, program_for
from .systems_file import SystemsFile, load, pair_of, to_bytes
from .transaction import (FileLock, Transaction, check_folder, check_regular_file, check_target,
                          journal_path, lock_path, recover, remove_stale_temps)

__all__ = ["run_file", "run_paths", "Rebuilder", "rebuild", "systems_paths", "previous_systems",
           "plan_steps", "initial_store", "retained_store", "retained_path", "retained_source",
           "Executor", "StepContext", "RunResult", "input_files"]


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


@dataclass
class RunResult:
    """What a run made and where it wrote it."""

    input: Path
    systems: SystemsFile
    written: list[Path] = field(default_factory=list)
    exports: list[Path] = field(default_factory=list)
    seconds: float = 0.0


def systems_paths(inp_path: Path) -> tuple[Path, Path]:
    """The HDF5 and text systems files that belong to an input file."""
    return inp_path.with_suffix(".h5"), inp_path.with_suffix(".Qdr")


def _existing(h5: Path, text: Path) -> Path | None:
    have = [p for p in (h5, text) if p.exists()]
    if not have:
        return None
    return max(have, key=lambda p: p.stat().st_mtime_ns)


def input_files(paths) -> list[Path]:
    """Expand folders into the ``.Inp`` files below them (sorted)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(q for q in p.rglob("*") if q.suffix.lower() == ".inp" and q.is_file())
            if not found:
                raise FlixpyError(f"{p}: no .Inp files in this folder")
            out.extend(found)
        else:
            out.append(check_regular_file(p))   # /dev/zero never ends, a FIFO blocks
    return out


class Executor:
    """Runs datasets of one input file against a systems store.

    Each dataset is run by its program (:data:`flixpy.programs.PROGRAMS`),
    which reaches what the dataset refers to through a :class:`StepContext`.

    Parameters
    ----------
    inp : InputFile
    store : SystemsFile
        Read and updated by every step.
    out_dir : Path
        Where the queued Matlab conversions will be written.
    log : callable
        Progress messages.
    replacements : dict, optional
        ``{(kind, title): dataset}``: datasets used in place of the file's
        own ones wherever they are run or referred to (a parameter sweep
        replaces the flight vehicle, and the mixing logic then sees it too).

    Attributes
    ----------
    exports : list of Dataset
        The conversions queued by the steps, to be written after the run.
    looked_up : set of (kind, title)
        The datasets the steps run so far looked up by reference.
    """

    def __init__(self, inp: InputFile, store: SystemsFile, out_dir: Path,
                 log: Callable[[str], None], replacements: dict | None = None):
        self.inp = inp
        self.store = store
        self.out_dir = out_dir
        self.log = log
        self.replacements = dict(replacements or {})
        self.exports: list[ds.Dataset] = []
        self.looked_up: set[tuple[str, str]] = set()

    def dataset(self, cls, ref, d: ds.Dataset) -> ds.Dataset:
        """The dataset of kind ``cls`` titled ``ref`` (its replacement if any),
        for dataset ``d``; an unknown title is reported at ``ref``'s line."""
        text = ref.text if isinstance(ref, ds.Ref) else str(ref)
        key = (cls.KIND, normalize_title(text))
        found = self.replacements.get(key) or self.inp.find(cls, text)
        if found is None:
            hint = did_you_mean(text, self.inp.titles(cls.KIND), none="the file has none")
            raise FlixpyError(f"no {cls.KIND} dataset titled '{text}' in this file{hint}",
                              file=d.file, line=getattr(ref, "line", None), kind=d.KIND,
                              title=d.title)
        self.looked_up.add(key)
        return found

    # -- one dataset ------------------------------------------------------------
    def execute(self, d: ds.Dataset) -> str:
        """Run one dataset (or its replacement); return a one-line summary."""
        d = self.replacements.get((d.KIND, d.title), d)
        source = f"{printable(self.inp.name)}: {d.KIND} '{d.title}'"
        try:
            made = self._run_program(d)
        except FlixpyError as exc:
            raise exc.located(**d.where) from None
        except ValueError as exc:
            # a program or physics function refusing the dataset's values
            # (e.g. Euler kinematics at theta0 = 90 deg): the user's input
            raise _program_error(exc).located(**d.where) from None
        if made is None:
            return "queued for export"
        made.source = source
        if d.comments and not made.comments:
            made.comments = list(d.comments)
        if isinstance(made, System):
            self.store.put_system(made)
            return f"system: {made.n_inputs} inputs, {made.n_states} states, {made.n_outputs} outputs"
        self.store.put_matrix(made)
        r, c = made.shape
        return f"matrix {made.name}: {r}x{c}"

    def _run_program(self, d: ds.Dataset):
        if d.NOT_RUNNABLE:
            raise FlixpyError(d.NOT_RUNNABLE)
        program = program_for(type(d))
        if program is None:
            raise FlixpyError(f"no program for {d.KIND} datasets")
        return call_program(program, d, StepContext(self, d))


class StepContext:
    """What the program of dataset ``d`` may ask of the run
    (:class:`flixpy.programs.Context`): failed lookups are located at the
    reference's line in ``d``."""

    def __init__(self, run: Executor, d: ds.Dataset):
        self._run = run
        self._d = d
        self.log = run.log

    def _located(self, lookup, ref):
        text = ref.text if isinstance(ref, ds.Ref) else str(ref)
        try:
            return lookup(text)
        except FlixpyError as exc:
            d = self._d
            raise exc.located(file=d.file, line=getattr(ref, "line", None), kind=d.KIND,
                              title=d.title) from None

    def system(self, ref) -> System:
        return self._located(self._run.store.system, ref)

    def matrix(self, ref) -> Matrix:
        return self._located(self._run.store.matrix, ref)

    def dataset(self, cls, ref) -> ds.Dataset:
        return self._run.dataset(cls, ref, self._d)

    def export(self, dataset: ds.Dataset) -> None:
        self._run.exports.append(dataset)


def _program_error(exc: ValueError) -> ProgramError:
    # numerical failures (LinAlgError is a ValueError) are call_program's
    return ProgramError(str(exc) or type(exc).__name__)


def plan_steps(inp: InputFile, dataset: str | None = None):
    """What a run executes: (the batch or None, list of (dataset, batch line or None)).

    The first batch of the file; or the dataset titled ``dataset`` (a batch
    title gives that batch); or, with no batch, every dataset in file order.
    """
    if dataset is not None:
        title = normalize_title(dataset)
        hits = [d for d in inp.datasets if d.title == title]
        if not hits:
            raise FlixpyError(f"no dataset titled '{title}'"
                              + did_you_mean(title, [d.title for d in inp.datasets],
                                             none="the file has no datasets"), file=inp.name)
        makers = [d for d in hits if not d.EXPORTS]
        d = (makers or hits)[0]
        if isinstance(d, ds.Batch):
            return d, _batch_steps(inp, d)
        return None, [(d, None)]
    if inp.batches:
        b = inp.batches[0]
        return b, _batch_steps(inp, b)
    return None, [(d, None) for d in inp.datasets if not d.NOT_RUNNABLE]


def _batch_steps(inp: InputFile, batch: ds.Batch):
    steps = []
    for s in batch.steps:
        if s.kind == "retain":
            continue
        d = inp.find(s.kind, s.title)
        if d is None:
            hint = did_you_mean(s.title, inp.titles(s.kind), none="the file has none")
            raise FlixpyError(f"{s.keyword} : {s.title}: no {s.kind} dataset with this title{hint}",
                              file=inp.name, line=s.line, kind=batch.KIND, title=batch.title)
        steps.append((d, s.line))
    return steps


def retained_store(inp: InputFile, batch: ds.Batch, previous: Path | None,
                   target_name: str) -> SystemsFile:
    """A fresh store holding only the batch's ``Retain Matrix`` matrices,
    taken from the previous systems file ``previous`` (None: there is none)."""
    old = load(previous) if previous is not None and batch.retained else SystemsFile()
    store = SystemsFile()
    for s in batch.retained:
        try:
            store.put_matrix(old.matrix_by_title(s.title))
        except FlixpyError:
            where = previous.name if previous else f"{target_name} (it does not exist yet)"
            raise FlixpyError(f"Retain Matrix : {s.title}: no matrix with this title in {where}; "
                              "write it there in the text form (see docs/formats.md)",
                              file=inp.name, line=s.line, kind=batch.KIND, title=batch.title) from None
    return store


def initial_store(inp: InputFile, batch: ds.Batch | None, previous: Path | None,
                  target_name: str) -> SystemsFile:
    """The store a run starts from: for a batch, only its retained matrices
    (:func:`retained_store`); otherwise the previous systems file (or an
    empty one), which the run updates."""
    if batch is not None:
        return retained_store(inp, batch, previous, target_name)
    return load(previous) if previous is not None else SystemsFile()


def previous_systems(path: Path) -> Path | None:
    """The existing systems file of an input file: the newer of ``.h5`` and ``.Qdr``."""
    return _existing(*systems_paths(path))


def retained_path(inp_path: Path) -> Path:
    """The retained-matrices file of an input file: ``<input>.retained.Qdr``.

    When it exists, the ``Retain Matrix`` lines of a batch read their
    matrices from it instead of from the previous systems file, and no run
    ever writes it: a project (like the bundled example) keeps its LQR
    weights there under version control while the systems files are
    rebuilt.  Without it, the matrices come from the systems file the run
    rewrites, as in Flixan.
    """
    inp_path = Path(inp_path)
    return inp_path.with_name(inp_path.stem + ".retained.Qdr")


def retained_source(inp_path: Path) -> Path | None:
    """Where a batch of this input reads its retained matrices:
    :func:`retained_path` when it exists, else :func:`previous_systems`."""
    retained = retained_path(inp_path)
    return retained if retained.exists() else previous_systems(inp_path)


def run_file(path, *, dataset: str | None = None, systems: str | Path | None = None,
             out_dir: str | Path | None = None, log: Callable[[str], None] = _stderr,
             lock_timeout: float | None = None, hint: str = "") -> RunResult:
    """Run one input file; see the module docstring.

    Parameters
    ----------
    path : path-like
        The ``.Inp`` file.
    dataset : str, optional
        Run only the dataset with this title (a batch title runs that batch).
    systems : path-like, optional
        The systems file to write (``.h5`` or ``.Qdr``); by default both
        ``<input>.h5`` and ``<input>.Qdr`` beside the input.  A batch's
        retained matrices come from it when it exists, else from the
        systems file beside the input.
    out_dir : path-like, optional
        Where Matlab files go (default: the input's folder).
    lock_timeout : float, optional
        Seconds to wait for another run writing the same systems file
        (default: as long as it takes).
    hint : str, optional
        Appended to the message when an output cannot be written, e.g. how
        to write elsewhere (the command line names its options there).

    Raises
    ------
    FlixpyError
        Nothing was written: every previous output is as it was.
    """
    t0 = time.perf_counter()
    path = Path(check_regular_file(path))
    targets = [Path(systems)] if systems is not None else list(systems_paths(path))
    # a commit a killed run left half done is completed first, whatever the input holds now
    _complete_interrupted_commit(targets, log, lock_timeout, hint)
    inp = parse_file(path)
    out = Path(out_dir) if out_dir else path.parent
    batch, steps = plan_steps(inp, dataset)
    if batch is None and not steps:       # e.g. only a dispersion analysis: nothing is written
        log(f"{inp.name}: nothing to run (no batch and no dataset that makes a system: "
            + ", ".join(sorted({d.KIND for d in inp.datasets})) + ")")
        return RunResult(input=path, systems=SystemsFile(), seconds=time.perf_counter() - t0)
    # say now, not after the work, when the results could not be written
    for target in targets:
        check_target(target, hint)
    if out.is_dir():
        check_folder(out, hint)
    elif not out.parent.is_dir():
        raise FlixpyError(f"{out}: cannot create this folder: {out.parent} does not exist")
    with FileLock(lock_path(targets[0]), ", ".join(t.name for t in targets), log=log,
                  timeout=lock_timeout, hint=hint):
        journal = journal_path(targets[0])
        recover(journal, log)
        for folder in dict.fromkeys([t.parent for t in targets] + [out]):
            remove_stale_temps(folder, [t.name for t in targets], log)
        previous = next((t for t in targets if t.exists()), None) if systems is not None \
            else _existing(*targets)
        retained = retained_path(path)
        source = previous
        if batch is not None:
            # a new --systems file: the weights are still beside the input
            source = retained if retained.exists() else (
                previous or (_existing(*systems_paths(path)) if systems is not None else None))
        try:
            store = initial_store(inp, batch, source, targets[-1].name)
        except UnreadableFileError as exc:
            other = pair_of(previous) if previous is not None else None
            if other is not None and other.exists() and exc.file == str(previous):
                exc.message += (f" (delete it to read {other.name} instead, or restore it "
                                "from a backup)")
            raise
        if batch is not None:
            log(f"{inp.name}: batch '{batch.title}' ({len(steps)} steps, "
                f"{len(batch.retained)} retained matrices"
                + (f" from {retained.name}" if source == retained and batch.retained else "")
                + ")")
        run = Executor(inp, store, out, log)
        for i, (d, _line) in enumerate(steps, start=1):
            log(f"  [{i}/{len(steps)}] {d.KIND} '{d.title}'")
            what = run.execute(d)
            log(f"      -> {what}")

        # every output staged in memory, then committed together
        from .programs.export import export_files

        result = RunResult(input=path, systems=store)
        txn = Transaction(hint, journal=journal)
        if not out.is_dir():
            txn.make_folder(out)
        for target in targets:
            txn.add(target, to_bytes(store, target))
            result.written.append(target)
        for d in run.exports:
            for target, data in export_files(d, store, out):
                if not target.parent.is_dir():
                    txn.make_folder(target.parent, parents=True)
                txn.add(target, data)
                result.exports.append(target)
        txn.commit()
    result.seconds = time.perf_counter() - t0
    log(f"{inp.name}: wrote {', '.join(p.name for p in result.written)}"
        + (f" and {len(result.exports)} Matlab files" if result.exports else "")
        + f" ({result.seconds:.2f} s)")
    return result


def _complete_interrupted_commit(targets: list[Path], log: Callable[[str], None],
                                 lock_timeout: float | None, hint: str) -> None:
    """Complete the commit journal a killed run of these targets left
    (:func:`flixpy.transaction.recover`), holding their lock; nothing when
    there is none.  A run does this before it reads its input, so that an
    input with an error does not leave a mixed set of outputs behind."""
    journal = journal_path(targets[0])
    if not os.path.lexists(journal):
        return
    with FileLock(lock_path(targets[0]), ", ".join(t.name for t in targets), log=log,
                  timeout=lock_timeout, hint=hint):
        recover(journal, log)


def run_paths(paths, log: Callable[[str], None] = _stderr,
              error: Callable[[str], None] | None = None,
              **kw) -> tuple[list[RunResult], list[tuple[Path, FlixpyError]]]:
    """Run several input files (folders expand to their ``.Inp`` files) in turn.

    A failing file is reported (to ``error``, default ``log``) and the others
    still run.
    """
    error = error or log
    results, failures = [], []
    for p in input_files(paths):
        try:
            results.append(run_file(p, log=log, **kw))
        except FlixpyError as exc:
            failures.append((p, exc))
            error(f"flixpy: error: {exc}")
    return results, failures


# ------------------------------------------------------------------ rebuilding
def _quiet(msg: str) -> None:
    pass


def _snapshot(store: SystemsFile) -> SystemsFile:
    """A copy of the store's tables (the systems and matrices themselves are shared)."""
    new = SystemsFile()
    new.systems = dict(store.systems)
    new.matrices = dict(store.matrices)
    return new


class Rebuilder:
    """An input file parsed once, rebuilt in memory with datasets replaced.

    For callers that rebuild one model many times with a few datasets
    changed -- a parameter sweep, a Monte Carlo dispersion, a tuner.  At
    construction the file is parsed, the retained matrices are read (as
    ``flixpy run`` reads them) and the file's steps are run once as they are
    (the nominal run), keeping the store after every step.  A rebuild then
    starts from the store before the first step that a replaced dataset
    affects -- the step that runs it or the first that looks it up by title
    (the mixing logic looks up its vehicle) -- runs the steps from there with
    the replacements, and stops after the step that makes ``until``.  It reads
    and writes no file.

    Parameters
    ----------
    source : path-like or InputFile
        The ``.Inp`` file, or one already parsed (:func:`flixpy.inp.parse_file`).
        The steps are those of ``flixpy run`` (:func:`plan_steps`) without the
        Matlab conversions.
    until : str, optional
        Title of the last system (or matrix) needed: no step after the one
        that makes it is run, at construction or by :meth:`build`.
    retained : SystemsFile, optional
        The store the run starts from (:func:`initial_store`); by default
        read from the systems file beside the input, the newer of ``.h5``
        and ``.Qdr``.
    log : callable, optional
        Progress lines of the programs (LQR logs its design); default: none.

    Attributes
    ----------
    inp : InputFile
    steps : list of Dataset
        The steps a full rebuild runs, in order.
    nominal : SystemsFile
        What the nominal run made.
    builds : int
        How many times :meth:`build` was called.

    Examples
    --------
    >>> from flixpy import datasets as ds
    >>> rb = Rebuilder("Space_Plane_T82.Inp", until="Open-Loop System at T=82 sec")
    >>> vehicle = rb.find(ds.FlightVehicle)
    >>> heavier = dataclasses.replace(vehicle, mass_slug=1.02 * vehicle.mass_slug)
    >>> sf = rb.build(heavier)                      # nothing written
    >>> sf.system("Open-Loop System at T=82 sec")
    """

    def __init__(self, source, *, until: str | None = None, retained: SystemsFile | None = None,
                 log: Callable[[str], None] = _quiet):
        self.inp = source if isinstance(source, InputFile) else parse_file(source)
        self.log = log
        batch, steps = plan_steps(self.inp, None)
        steps = [d for d, _line in steps if not d.EXPORTS]
        self.until = normalize_title(until) if until is not None else None
        if self.until is not None:
            steps = steps[:self._end(steps, self.until)]
        self.steps = steps
        if retained is None:
            path = Path(self.inp.path)
            retained = initial_store(self.inp, batch, retained_source(path),
                                     path.with_suffix(".Qdr").name)
        # the nominal run: the store before every step and the datasets each step uses
        store = _snapshot(retained)
        run = Executor(self.inp, store, Path(self.inp.path).parent, self.log)
        self._before: list[SystemsFile] = []
        self._first_use: dict[tuple[str, str], int] = {}
        for i, d in enumerate(self.steps):
            self._before.append(_snapshot(store))
            run.looked_up = {(d.KIND, d.title)}
            run.execute(d)
            for key in run.looked_up:
                self._first_use.setdefault(key, i)
        self.nominal = store
        self.builds = 0

    def _end(self, steps, title: str) -> int:
        made = [i for i, d in enumerate(steps) if d.title == title]
        if not made:
            raise FlixpyError(f"no step of this file makes '{title}' "
                              f"(steps: {', '.join(d.title for d in steps)})", file=self.inp.name)
        return made[-1] + 1

    def find(self, cls, title: str | None = None) -> ds.Dataset:
        """The file's dataset of kind ``cls`` titled ``title`` (default: the
        only one of that kind), to copy and change for :meth:`build`."""
        hits = [d for d in self.inp.datasets if isinstance(d, cls)
                and (title is None or d.title == normalize_title(title))]
        if not hits:
            raise FlixpyError(f"no {cls.KIND} dataset" + (f" titled '{title}'" if title else "")
                              + " in this file" + did_you_mean(title or "", self.inp.titles(cls.KIND),
                                                               none="the file has none"),
                              file=self.inp.name)
        if len(hits) > 1:
            raise FlixpyError(f"{len(hits)} {cls.KIND} datasets in this file: name one ("
                              + ", ".join(d.title for d in hits) + ")", file=self.inp.name)
        return hits[0]

    def _replacements(self, replacements) -> dict:
        out = {}
        for d in replacements:
            if self.inp.find(type(d), d.title) is None:
                raise FlixpyError(f"a replacement must stand for one of the file's datasets: no "
                                  f"{d.KIND} dataset titled '{d.title}'"
                                  + did_you_mean(d.title, self.inp.titles(d.KIND),
                                                 none="the file has none"),
                                  file=self.inp.name)
            out[(d.KIND, d.title)] = d
        return out

    def _span(self, keys, until: str | None) -> tuple[int, int]:
        end = self._end(self.steps, normalize_title(until)) if until is not None else len(self.steps)
        start = min((self._first_use.get(k, len(self.steps)) for k in keys), default=end)
        return min(start, end), end

    def affected(self, *replacements, until: str | None = None) -> list[ds.Dataset]:
        """The steps :meth:`build` reruns for these replacements (none: they
        change nothing up to ``until``)."""
        start, end = self._span(self._replacements(replacements), until)
        return self.steps[start:end]

    def build(self, *replacements: ds.Dataset, until: str | None = None) -> SystemsFile:
        """The systems file of the steps with datasets replaced, in memory.

        Parameters
        ----------
        *replacements : Dataset
            Each stands for the file's dataset of its kind and title
            (typically ``dataclasses.replace(rb.find(...), ...)``).
        until : str, optional
            Stop after the step that makes this title (default: the
            constructor's ``until``, or every step).

        Returns
        -------
        SystemsFile
            The retained matrices and everything the steps up to ``until``
            made.  Systems a rebuild did not rerun are the nominal run's own
            objects: read them, do not change them.
        """
        replace = self._replacements(replacements)
        start, end = self._span(replace, until)
        store = _snapshot(self._before[start] if start < len(self._before) else self.nominal)
        run = Executor(self.inp, store, Path(self.inp.path).parent, self.log, replacements=replace)
        for d in self.steps[start:end]:
            run.execute(d)
        self.builds += 1
        return store


def rebuild(source, *replacements: ds.Dataset, until: str | None = None) -> SystemsFile:
    """Run an input file in memory with datasets replaced (one
    :class:`Rebuilder` build; make a Rebuilder to rebuild many times)."""
    return Rebuilder(source, until=until).build(*replacements)
