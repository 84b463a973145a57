"""The HDF5 form of the systems file (``.h5``).

Layout (see ``docs/formats.md`` section 2)::

    /                      attrs: format = "flixpy systems file", version = 1,
                                  generation (16 hex digits, see flixpy.generation)
    /systems/<i>           i = 0, 1, ... in stored order
        attrs:  title, source                  (UTF-8 strings)
        datasets: A, B, C, D                   (float64, 2-D, possibly 0 x k)
                  inputs, states, outputs      (1-D UTF-8 string datasets)
                  comments                     (1-D UTF-8 string dataset)
    /matrices/<i>
        attrs:  title, name, source
        datasets: values (float64, 2-D), comments

Group names are indices because titles may contain ``/``.

The writer builds the file in memory (h5py's ``core`` driver without a
backing store) and returns its bytes, so writing to disk is an ordinary
file write (:mod:`flixpy.transaction`): a full disk is a plain ``OSError``,
never a failure inside the HDF5 library.  Everything it writes is covered by
a checksum: every non-empty dataset has HDF5's Fletcher-32 filter (labels
and comments are fixed-length strings, so their text is in the dataset), the
file format is HDF5 1.8's (``libver v108``), whose superblock and object
headers carry metadata checksums, and the reader recomputes the generation
from what it read (which covers the attribute strings too).

The reader reads the whole file into memory first (no HDF5 file name: any
file name works, and a device or FIFO is refused before reading), follows no
links, checks every size against the file before reading data, and turns
every problem into a :class:`~flixpy.errors.UnreadableFileError`
``FILE: not a readable flixpy systems file: WHY``.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from .errors import FlixpyError, UnreadableFileError
from .generation import generation
from .model import Matrix, System, SystemsFile

__all__ = ["read_hdf5", "write_hdf5", "hdf5_bytes", "hdf5_image", "HDF5_FORMAT",
           "HDF5_FORMAT_VERSION"]

HDF5_FORMAT = "flixpy systems file"
HDF5_FORMAT_VERSION = 1
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_LIBVER = ("v108", "v108")
_FILTER_DEFLATE, _FILTER_SHUFFLE, _FILTER_FLETCHER32 = 1, 2, 3
_DEFLATE_MAX_RATIO = 1032          # the most deflate can compress
_RE_INDEX = re.compile(r"^(0|[1-9][0-9]{0,8})$")
_UNREADABLE = "not a readable flixpy systems file"


def _h5py():
    try:
        import h5py
    except ImportError:  # pragma: no cover - h5py is a dependency
        raise FlixpyError("HDF5 systems files need the h5py package") from None
    return h5py


def _check_str(s: str, what: str, path) -> str:
    s = str(s)
    if "\x00" in s:
        raise FlixpyError(f"{what} contains a NUL character, which an HDF5 string "
                          f"cannot hold", file=str(path))
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        raise FlixpyError(f"{what} is not valid Unicode text (lone surrogate)",
                          file=str(path)) from None
    return s


# ---------------------------------------------------------------------------
# writing

def hdf5_image(fill) -> bytes:
    """The bytes of an HDF5 file that ``fill(f)`` builds in memory (an
    ``io.BytesIO``, h5py's file-object driver): any HDF5 output flixpy
    writes is made this way and written by :mod:`flixpy.transaction`.

    The bytes are taken after the file is closed, when HDF5 has finished
    its superblock: the image of a file still open (``get_file_image`` of
    the core driver) carries a stale superblock checksum with HDF5 1.12 and
    1.14 (h5py 3.8 to 3.15; HDF5 2.0 in h5py 3.16 does not) and reads back
    as "incorrect metadata checksum".
    """
    h5py = _h5py()
    buf = io.BytesIO()
    with h5py.File(buf, "w", libver=_LIBVER) as f:
        fill(f)
    return buf.getvalue()


def hdf5_bytes(sf: SystemsFile, path="<memory>") -> bytes:
    """The bytes of the HDF5 systems file of ``sf`` (built in memory).

    Parameters
    ----------
    sf : SystemsFile
    path : str or path-like, optional
        Named in error messages.

    Raises
    ------
    FlixpyError
        If a string cannot be stored (NUL characters, lone surrogates).
    """
    h5py = _h5py()

    def fixed(items, what):
        data = [_check_str(x, what, path).encode("utf-8") for x in items]
        n = max([len(b) for b in data] + [1])
        return np.array(data, dtype=h5py.string_dtype("utf-8", n)).reshape(len(data))

    def attr(obj, name, value, what):
        # variable-length (h5py reads them as str); their text is in the global
        # heap, which has no checksum: the generation check covers it
        obj.attrs[name] = _check_str(value, what, path)

    def dataset(group, name, a):
        kw = {}
        if a.size and a.nbytes < (1 << 30):
            kw = {"chunks": a.shape, "fletcher32": True}   # one chunk, one checksum
        elif a.size:
            kw = {"chunks": True, "fletcher32": True}
        group.create_dataset(name, data=a, **kw)

    def floats(group, name, a):
        dataset(group, name, np.ascontiguousarray(a, dtype=np.float64))

    def strings(group, name, items, what):
        dataset(group, name, fixed(items, what))

    def fill(f):
        attr(f, "format", HDF5_FORMAT, "format")
        f.attrs["version"] = np.int64(HDF5_FORMAT_VERSION)
        attr(f, "generation", generation(sf), "generation")
        gs = f.create_group("systems")
        for i, s in enumerate(sf.systems.values()):
            g = gs.create_group(str(i))
            where = f"system '{s.title}'"
            attr(g, "title", s.title, f"{where}: title")
            attr(g, "source", s.source, f"{where}: source")
            for letter, a in zip("ABCD", (s.A, s.B, s.C, s.D)):
                floats(g, letter, a)
            strings(g, "inputs", s.inputs, f"{where}: an input label")
            strings(g, "states", s.states, f"{where}: a state label")
            strings(g, "outputs", s.outputs, f"{where}: an output label")
            strings(g, "comments", s.comments, f"{where}: a comment")
        gm = f.create_group("matrices")
        for i, m in enumerate(sf.matrices.values()):
            g = gm.create_group(str(i))
            where = f"matrix {m.name}"
            attr(g, "title", m.title, f"{where}: title")
            attr(g, "name", m.name, f"{where}: name")
            attr(g, "source", m.source, f"{where}: source")
            floats(g, "values", m.values)
            strings(g, "comments", m.comments, f"{where}: a comment")

    return hdf5_image(fill)


def write_hdf5(sf: SystemsFile, path) -> None:
    """Write ``sf`` to ``path`` as HDF5, replacing the file atomically.

    Parameters
    ----------
    sf : SystemsFile
    path : str or path-like

    Raises
    ------
    FlixpyError
        If a string cannot be stored (NUL characters) or the file cannot be
        written (the file is then unchanged).
    """
    from .transaction import write_file

    write_file(path, hdf5_bytes(sf, path))


# ---------------------------------------------------------------------------
# reading

def read_hdf5(path) -> SystemsFile:
    """Read an HDF5 systems file written by :func:`write_hdf5`.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    SystemsFile
        With ``path`` set, ``generation`` the file's generation (None for a
        file written before flixpy stored it); items in stored order.

    Raises
    ------
    FlixpyError
        ``no such systems file`` when it does not exist;
        :class:`~flixpy.errors.UnreadableFileError` ``not a readable flixpy
        systems file: WHY`` when it is not HDF5, is another program's HDF5
        file (``foreign``), or is damaged: a checksum fails (``checksum
        mismatch in system 'X'``), a group, attribute or dataset is missing,
        of the wrong kind, type or size, or a link is found.
    """
    from .transaction import check_regular_file, read_regular_file

    path = Path(path)
    fname = str(path)
    if not path.exists() and not path.is_symlink():
        raise FlixpyError("no such systems file", file=fname)
    check_regular_file(path, "systems file")
    data = read_regular_file(path, "systems file")       # opened without blocking on a FIFO
    return _Reader(data, fname).read(path)


def _clean(exc: BaseException) -> str:
    """An h5py/HDF5 message without its call-stack wording."""
    msg = str(exc).strip().strip("'\"")
    msg = re.sub(r"^(Unable to|Can't) synchronously ", "", msg)
    msg = re.sub(r"^(Unable to|Can't) ", "", msg)
    return msg or type(exc).__name__


_H5_ERRORS = (OSError, KeyError, RuntimeError, ValueError, TypeError, IndexError,
              OverflowError, UnicodeError, AttributeError)


class _Reader:
    """One read of one HDF5 systems file held in memory."""

    def __init__(self, data: bytes, fname: str):
        self.data = data
        self.fname = fname
        self.size = len(data)
        self.item = None        # "system 'X'" or "matrix 'Y'" being read
        self.where = "/"        # HDF5 path being read

    def fail(self, why: str, foreign: bool = False) -> UnreadableFileError:
        return UnreadableFileError(f"{_UNREADABLE}: {why}", file=self.fname, foreign=foreign)

    def read(self, path: Path) -> SystemsFile:
        h5py = _h5py()
        if not self._has_signature():
            if self.size == 0:
                raise self.fail("the file is empty", foreign=True)
            raise self.fail("not an HDF5 file (a text systems file needs a .Qdr "
                            "extension, not .h5)", foreign=True)
        try:
            f = h5py.File(io.BytesIO(self.data), "r")
        except MemoryError:
            raise self.fail("not enough memory to open it") from None
        except _H5_ERRORS as e:
            if isinstance(e, FlixpyError):
                raise
            raise self._open_failure(_clean(e)) from None
        try:
            with f:
                sf = self._read(f, h5py)
        except FlixpyError:
            raise
        except MemoryError:
            raise self.fail(f"{self.where}: not enough memory to read it") from None
        except _H5_ERRORS as e:
            raise self._h5_failure(e) from None
        sf.path = path
        return sf

    def _has_signature(self) -> bool:
        # HDF5 looks for its signature at 0, 512, 1024, 2048, ... (a user block)
        at = 0
        while at + 8 <= self.size:
            if self.data[at:at + 8] == HDF5_SIGNATURE:
                return True
            at = 512 if at == 0 else 2 * at
        return False

    def _open_failure(self, msg: str) -> UnreadableFileError:
        low = msg.lower()
        m = re.search(r"truncated file: eof = (\d+).*stored_eof = (\d+)", msg)
        if m:
            return self.fail(f"truncated: the file has {m.group(1)} bytes, its HDF5 header "
                             f"says {m.group(2)}")
        if "metadata checksum" in low:
            return self.fail("HDF5 metadata checksum mismatch in the file header: the file "
                             "was damaged after it was written")
        return self.fail(f"damaged HDF5 file ({msg})")

    def _h5_failure(self, e: BaseException) -> UnreadableFileError:
        msg = _clean(e)
        low = msg.lower()
        if "metadata checksum" in low:
            return self.fail(f"{self.where}: HDF5 metadata checksum mismatch: the file "
                             "was damaged after it was written")
        if "filter returned failure" in low or "fletcher" in low or "checksum" in low:
            # the only filter flixpy writes is Fletcher-32
            what = f"{self.item} ({self.where})" if self.item else self.where
            return self.fail(f"checksum mismatch in {what}: the file was damaged after it "
                             "was written")
        return self.fail(f"{self.where}: damaged HDF5 structure ({msg})")

    # -- structure ------------------------------------------------------------
    def _child(self, group, name, kind, required=True):
        """The child ``name`` of ``group``: a hard link to a Group or Dataset."""
        h5py = _h5py()
        gp = group.name.rstrip("/") + "/" + name
        self.where = gp
        try:
            link = group.get(name, getlink=True)
        except _H5_ERRORS as e:
            raise self._h5_failure(e) from None
        if link is None:
            if required:
                parent = group.name if group.name != "/" else ""
                what = "group" if kind is h5py.Group else "dataset"
                raise self.fail(f"{parent or '/'}: missing {what} '{name}'"
                                if parent else f"missing group /{name}")
            return None
        if isinstance(link, h5py.SoftLink):
            raise self.fail(f"{gp} is a soft link (to {link.path}); a systems file has "
                            "no links")
        if isinstance(link, h5py.ExternalLink):
            raise self.fail(f"{gp} is an external link (to {link.filename}:{link.path}); "
                            "a systems file has no links")
        if not isinstance(link, h5py.HardLink):
            raise self.fail(f"{gp} is a link of an unknown kind; a systems file has no links")
        obj = group[name]
        if not isinstance(obj, kind):
            want = "a group" if kind is h5py.Group else "a dataset"
            got = "a group" if isinstance(obj, h5py.Group) else (
                "a dataset" if isinstance(obj, h5py.Dataset) else "another kind of object")
            raise self.fail(f"{gp} is {got}, expected {want}")
        return obj

    def _attr(self, obj, name, required=True, kind="string"):
        gp = obj.name
        self.where = gp
        if name not in obj.attrs:
            if required:
                raise self.fail(f"{gp}: missing attribute '{name}'")
            return None
        aid = obj.attrs.get_id(name)
        shape, dt = aid.shape, aid.dtype
        if shape not in ((), (1,)):
            raise self.fail(f"{gp}: attribute '{name}' has shape {shape}, expected one value")
        if kind == "int":
            if dt.kind not in "iu":
                raise self.fail(f"{gp}: attribute '{name}' is not a whole number")
            return int(np.asarray(obj.attrs[name]).reshape(()))
        if dt.kind not in "SOU":
            raise self.fail(f"{gp}: attribute '{name}' is not a string")
        if dt.kind == "S" and dt.itemsize > self.size:
            raise self.fail(f"{gp}: attribute '{name}' is larger than the file")
        v = obj.attrs[name]
        if isinstance(v, np.ndarray):
            v = v.reshape(())[()]
        if isinstance(v, bytes):
            try:
                v = v.decode("utf-8")
            except UnicodeDecodeError:
                raise self.fail(f"{gp}: attribute '{name}' is not valid UTF-8 text") from None
        if not isinstance(v, str):
            raise self.fail(f"{gp}: attribute '{name}' is not a string")
        return v

    def _check_size(self, d, gp):
        """The data of ``d`` fits in the file (before it is read)."""
        nbytes = int(np.prod(d.shape, dtype=object)) * max(d.dtype.itemsize, 1)
        plist = d.id.get_create_plist()
        limit = self.size
        for i in range(plist.get_nfilters()):
            code, _flags, _values, fname = plist.get_filter(i)
            if code == _FILTER_DEFLATE:
                limit = _DEFLATE_MAX_RATIO * self.size
            elif code not in (_FILTER_SHUFFLE, _FILTER_FLETCHER32):
                name = fname.decode("ascii", "replace") if isinstance(fname, bytes) else fname
                raise self.fail(f"{gp} uses HDF5 filter {code} ({name}), which flixpy "
                                "does not read")
        if nbytes > limit:
            raise self.fail(f"{gp}: a {' x '.join(map(str, d.shape))} dataset "
                            f"({_human(nbytes)}) cannot be stored in a file of "
                            f"{_human(self.size)}")

    def _floats(self, g, name, shape=None):
        d = self._child(g, name, _h5py().Dataset)
        gp = d.name
        if d.ndim != 2 or d.dtype.kind not in "fiu":
            raise self.fail(f"{gp}: expected a 2-D float64 dataset, found "
                            f"{d.ndim}-D {_dtype_name(d.dtype)}")
        if shape is not None:
            want = tuple(shape)
            if d.shape != want:
                raise self.fail(f"{gp}: has shape {d.shape[0]} x {d.shape[1]}, expected "
                                f"{want[0]} x {want[1]} (from the sizes of A, B and C)")
        self._check_size(d, gp)
        self.where = gp
        return np.asarray(d[()], dtype=np.float64)

    def _strings(self, g, name, count=None, required=True):
        h5py = _h5py()
        d = self._child(g, name, h5py.Dataset, required=required)
        if d is None:
            return []
        gp = d.name
        if d.ndim != 1 or d.dtype.kind not in "OSU" or (
                d.dtype.kind == "O" and h5py.check_string_dtype(d.dtype) is None):
            raise self.fail(f"{gp}: expected a 1-D string dataset, found {d.ndim}-D "
                            f"{_dtype_name(d.dtype)}")
        if count is not None and d.shape[0] != count:
            raise self.fail(f"{gp}: {d.shape[0]} labels for {count} {name}")
        if d.dtype.kind != "O":
            self._check_size(d, gp)
        elif d.shape[0] > self.size:
            raise self.fail(f"{gp}: {d.shape[0]} strings cannot be stored in a file of "
                            f"{_human(self.size)}")
        if d.shape[0] == 0:
            return []
        self.where = gp
        raw = d[()]
        out = []
        for x in raw:
            if isinstance(x, bytes):
                try:
                    x = x.decode("utf-8")
                except UnicodeDecodeError:
                    raise self.fail(f"{gp}: a string is not valid UTF-8 text") from None
            out.append(str(x))
        return out

    def _groups(self, f, name):
        """The item groups /name/0, /name/1, ... in order."""
        h5py = _h5py()
        self.item = None
        parent = self._child(f, name, h5py.Group)
        for key in self._ordered(parent):
            self.item = None
            yield self._child(parent, key, h5py.Group)
        self.item = None

    def _ordered(self, group):
        keys = list(group.keys())
        bad = [k for k in keys if not _RE_INDEX.match(k)]
        if bad:
            raise self.fail(f"{group.name}/{bad[0]}: group names under {group.name} must be "
                            "indices 0, 1, ...")
        return sorted(keys, key=int)

    # -- content --------------------------------------------------------------
    def _construct(self, g, cls, *args, **fields):
        """``cls(*args, **fields)`` (a System or a Matrix) with the source and
        comments group ``g`` stores; a value ``cls`` refuses makes the file
        unreadable at ``g``."""
        try:
            return cls(*args, **fields, source=self._attr(g, "source", required=False) or "",
                       comments=self._strings(g, "comments", required=False))
        except UnreadableFileError:
            raise
        except FlixpyError as e:
            raise self.fail(f"{g.name}: {e.message}") from None

    def _read(self, f, h5py) -> SystemsFile:
        self.where = "/"
        fmt = self._attr(f, "format", required=False)
        if fmt is None:
            raise self.fail(f"another program's HDF5 file (its root has no 'format' "
                            f"attribute {HDF5_FORMAT!r})", foreign=True)
        if fmt != HDF5_FORMAT:
            raise self.fail(f"another program's HDF5 file (its 'format' attribute is "
                            f"{fmt!r}, not {HDF5_FORMAT!r})", foreign=True)
        try:
            version = self._attr(f, "version", kind="int")
        except UnreadableFileError:
            raise self.fail("missing or bad root attribute 'version'") from None
        if version > HDF5_FORMAT_VERSION:
            raise self.fail(f"systems file format version {version} is newer than this "
                            f"flixpy reads ({HDF5_FORMAT_VERSION})")
        stored = self._attr(f, "generation", required=False)
        sf = SystemsFile()
        for g in self._groups(f, "systems"):
            gp = g.name
            title = self._attr(g, "title")
            self.item = f"system '{title}'"
            A = self._child(g, "A", h5py.Dataset)
            B = self._child(g, "B", h5py.Dataset)
            C = self._child(g, "C", h5py.Dataset)
            for d in (A, B, C):
                if d.ndim != 2:
                    raise self.fail(f"{d.name}: expected a 2-D float64 dataset, found "
                                    f"{d.ndim}-D {_dtype_name(d.dtype)}")
            n, m, p = A.shape[0], B.shape[1], C.shape[0]
            mats = [self._floats(g, "A", (n, n)), self._floats(g, "B", (n, m)),
                    self._floats(g, "C", (p, n)), self._floats(g, "D", (p, m))]
            s = self._construct(g, System, title, *mats, inputs=self._strings(g, "inputs", m),
                           states=self._strings(g, "states", n), outputs=self._strings(g, "outputs", p))
            if s.title in sf.systems:
                raise self.fail(f"{gp}: duplicate system title '{s.title}'")
            sf.put_system(s)
        for g in self._groups(f, "matrices"):
            gp = g.name
            name = self._attr(g, "name")
            self.item = f"matrix '{name}'"
            m = self._construct(g, Matrix, name=name, title=self._attr(g, "title"),
                           values=self._floats(g, "values"))
            if m.name in sf.matrices:
                raise self.fail(f"{gp}: duplicate matrix name {m.name}")
            if any(x.title == m.title for x in sf.matrices.values()):
                raise self.fail(f"{gp}: duplicate matrix title '{m.title}'")
            sf.put_matrix(m)
        self.item, self.where = None, "/"
        if stored is not None:
            actual = generation(sf)
            if actual != stored:
                raise self.fail(f"its content does not match its generation ({stored}): "
                                "the file was changed after flixpy wrote it")
        sf.generation = stored
        return sf


def _dtype_name(dt) -> str:
    kind = {"f": "float", "i": "integer", "u": "integer", "S": "string", "U": "string",
            "O": "object", "c": "complex", "V": "compound", "b": "boolean"}.get(dt.kind, str(dt))
    return kind


def _human(n: int) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} bytes"
