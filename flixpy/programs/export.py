"""CONVERT TO MATLAB FORMAT: systems as m-functions, matrices as ASCII files.

A *system* becomes an m-file holding a function with no arguments that
returns the four state-space matrices, or with one output a state-space
object carrying the signal names::

    function [A,B,C,D] = pitch_rb_t20
    % Pitch Design Model
    % Inputs  (1):
    %   1  Pitch TVC Command (DQ_tvc)
    ...
    A = [
      0  1
      -2.5  -0.10000000000000001
    ];
    ...
    if nargout <= 1
      ...
      A = ss(A, B, C, D, 'StateName', states, 'InputName', inputs, 'OutputName', outputs);
    end

so that Matlab and Octave scripts call it as ``[Ap,Bp,Cp,Dp] = pitch_rb_t20;``
(the seed's scripts) or ``sys = pitch_rb_t20;`` (Matlab's Control System
Toolbox; Octave's ``control`` package, which the function loads itself).
``ss`` needs a continuous-time system, which every flixpy system is (no
``Ts``).

With ``mat_format="binary"`` a system is also written as a MAT-file
``<name>.mat`` holding one struct ``<name>`` (:func:`system_to_mat`):
``A``, ``B``, ``C``, ``D``, ``title``, ``InputName``, ``StateName``,
``OutputName`` (cell arrays of labels), for ``load`` and
:func:`scipy.io.loadmat`.

A *matrix* becomes a plain ASCII numeric file ``<NAME>.mat`` (one matrix row
per line, ``%.16e``, the layout of Matlab's ``save -ascii -double``), which
``load NAME -ascii`` reads into a variable ``NAME``:

- Matlab's ``load NAME`` with no extension looks for ``NAME.mat``;
- Octave (checked with 7.3) looks for a file named exactly ``NAME`` first and
  then for ``NAME.mat``.

``NAME.mat`` is therefore the one name both read.  (A stale file named
exactly ``NAME`` in the same folder would shadow it in Octave.)

With ``mat_format="binary"`` a matrix becomes a real MAT-file instead
(level 5, written by :func:`scipy.io.savemat`, one variable ``NAME``), which
Matlab's and Octave's plain ``load NAME`` and :func:`scipy.io.loadmat` read
(:func:`matrix_to_mat`).  Systems are m-functions in both formats, and in
the binary one MAT-files too.

Numbers are written with 17 significant digits, which read back to the same
double.

:func:`export_files` makes the content of every file a dataset asks for,
as bytes, without writing anything; :func:`export` writes them.
"""

from __future__ import annotations

import io
import os
import re
import unicodedata
from pathlib import Path

import numpy as np

from ..errors import FlixpyError
from ..model import Matrix, System

__all__ = ["run", "system_to_mfile", "system_to_mat", "matrix_to_ascii", "matrix_to_mat", "export",
           "export_files",
           "matrix_filename", "check_matlab_identifier", "MATLAB_KEYWORDS", "MAT_FORMATS"]

#: Formats of an exported matrix: the ASCII file of ``load NAME -ascii`` (the
#: seed's scripts) or a binary level-5 MAT-file for plain ``load NAME``.
MAT_FORMATS = ("ascii", "binary")

#: The 116-byte descriptive text at the start of a binary MAT-file written
#: here (scipy puts the date there; a fixed text keeps the bytes reproducible).
MAT_HEADER_TEXT = b"MATLAB 5.0 MAT-file, written by flixpy"

#: Words Matlab reserves (``iskeyword``); they cannot name a function or variable.
MATLAB_KEYWORDS = frozenset("""
break case catch classdef continue else elseif end for function global if
otherwise parfor persistent return spmd switch try while
""".split())

#: Matlab's ``namelengthmax``.
MATLAB_NAME_MAX = 63

_RE_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_PER_LINE = 6  # numbers per physical line of an m-file matrix row


def check_matlab_identifier(name: str, what: str) -> str:
    """Return ``name`` if it is a valid Matlab identifier, else raise.

    Parameters
    ----------
    name : str
    what : str
        What the name is for, e.g. ``"m-file name"``, used in the message.

    Raises
    ------
    FlixpyError
        Unless ``name`` is a letter followed by letters, digits and ``_``,
        at most 63 characters, and not a Matlab keyword.
    """
    if not _RE_IDENT.match(name):
        raise FlixpyError(f"{what} {name!r} is not a valid Matlab name: it must start "
                          f"with a letter and contain only letters, digits and _")
    if len(name) > MATLAB_NAME_MAX:
        raise FlixpyError(f"{what} {name!r} is {len(name)} characters long; Matlab "
                          f"names have at most {MATLAB_NAME_MAX}")
    if name in MATLAB_KEYWORDS:
        raise FlixpyError(f"{what} {name!r} is a Matlab keyword")
    return name


def _function_name(filename: str) -> str:
    base = Path(str(filename)).name
    stem, ext = os.path.splitext(base)
    if ext and ext != ".m":
        raise FlixpyError(f"m-file name {base!r} must end in .m")
    return check_matlab_identifier(stem if ext else base, "m-file name")


def _comment(text: str) -> str:
    """Text safe for one Matlab ``%`` comment line."""
    return "".join(" " if unicodedata.category(ch) in ("Cc", "Zl", "Zp", "Cs") else ch
                   for ch in str(text)).rstrip()


def _num(x: float) -> str:
    # %.17g reads back to the same double; never a leading '+', so that a
    # row "1 -2" is two elements in Matlab's bracket syntax.
    return "%.17g" % float(x)


def _matlab_matrix(name: str, a: np.ndarray) -> list[str]:
    r, c = a.shape
    if r == 0 or c == 0:
        return [f"{name} = zeros({r},{c});"]
    lines = [f"{name} = ["]
    for row in a.tolist():
        cells = [_num(v) for v in row]
        chunks = [cells[i:i + _PER_LINE] for i in range(0, c, _PER_LINE)]
        for k, chunk in enumerate(chunks):
            tail = " ..." if k < len(chunks) - 1 else ""
            lines.append(("   " if k == 0 else "       ") + "  ".join(chunk) + tail)
    lines.append("];")
    return lines


def _matlab_string(text: str) -> str:
    """A Matlab single-quoted character vector of ``text`` (one line)."""
    return "'" + _comment(text).replace("'", "''") + "'"


def _matlab_cell(name: str, labels) -> list[str]:
    if not labels:
        return [f"{name} = cell(0, 1);"]
    return [f"{name} = {{"] + [f"  {_matlab_string(x)}" for x in labels] + ["};"]


def _ss_lines(fname: str) -> list[str]:
    """The end of the m-function: ``sys = NAME`` (one output) builds the
    named state-space object; Octave's control package is loaded if needed."""
    return [
        "if nargout <= 1",
        f"  % sys = {fname}: a state-space object with the signal names",
        "  if isempty(which('ss')) && exist('OCTAVE_VERSION', 'builtin')",
        "    try",
        "      pkg load control",
        "    catch",
        "    end",
        "  end",
        "  if isempty(which('ss'))",
        f"    error('flixpy:noss', ['sys = {fname} needs ss (Matlab''s Control System Toolbox, ' ...",
        "          'or Octave''s control package: pkg install -forge control); ' ...",
        f"          '[A,B,C,D] = {fname} gives the matrices']);",
        "  end",
        "  A = ss(A, B, C, D, 'StateName', states, 'InputName', inputs, 'OutputName', outputs);",
        "end",
    ]


def system_to_mfile(system: System, filename: str, origin: str | None = None) -> str:
    """The text of an m-file ``function [A,B,C,D] = NAME`` for ``system``.

    ``[A,B,C,D] = NAME`` gives the matrices; ``sys = NAME`` (one output, or
    none) a state-space object ``ss(A, B, C, D, 'StateName', ...,
    'InputName', ..., 'OutputName', ...)`` with the system's labels, in
    Matlab (Control System Toolbox) and Octave (the ``control`` package,
    loaded by the function).

    Parameters
    ----------
    system : System
    filename : str
        The m-file name, e.g. ``"pitch_rb_t20.m"`` (``.m`` may be left out);
        the function name is the file name without ``.m`` and must be a valid
        Matlab identifier.
    origin : str, optional
        Where the system came from (e.g. the systems-file name), written as
        a comment.

    Returns
    -------
    str
        The m-file text (LF line ends, final newline).

    Raises
    ------
    FlixpyError
        If the name is not a valid Matlab identifier.
    """
    fname = _function_name(filename)
    lines = [f"function [A,B,C,D] = {fname}",
             f"% {_comment(system.title)}"]
    lines += [f"% {_comment(c)}" for c in system.comments]
    if system.source:
        lines.append(f"% Source: {_comment(system.source)}")
    lines.append("% Converted by flixpy" + (f" from {_comment(origin)}" if origin else ""))
    for what, labels in (("Inputs ", system.inputs), ("States ", system.states),
                         ("Outputs", system.outputs)):
        lines.append(f"% {what} ({len(labels)}):")
        width = len(str(len(labels)))
        lines += [f"%   {str(i + 1).rjust(width)}  {_comment(x)}"
                  for i, x in enumerate(labels)]
    lines.append(f"%   [A,B,C,D] = {fname};   the matrices")
    lines.append(f"%   sys = {fname};         ss object with these labels (Matlab Control System"
                 " Toolbox; Octave control package)")
    for letter, a in zip("ABCD", (system.A, system.B, system.C, system.D)):
        lines += _matlab_matrix(letter, a)
    for name, labels in (("inputs", system.inputs), ("states", system.states),
                         ("outputs", system.outputs)):
        lines += _matlab_cell(name, labels)
    lines += _ss_lines(fname)
    lines.append("end")
    return "\n".join(lines) + "\n"


def system_to_mat(system: System, name: str) -> bytes:
    """The bytes of a binary MAT-file holding ``system`` as one struct ``name``.

    Fields ``A``, ``B``, ``C``, ``D`` (real doubles, shapes kept, bit-exact),
    ``title`` (text) and ``InputName``, ``StateName``, ``OutputName`` (column
    cell arrays of the labels, the property names of Matlab's ``ss``), so
    ``load NAME; sys = ss(NAME.A, NAME.B, NAME.C, NAME.D, 'InputName',
    NAME.InputName, ...)`` rebuilds it.  Level 5, uncompressed, fixed header
    text (the same system gives the same bytes); read by Matlab, Octave and
    :func:`scipy.io.loadmat`.

    Raises
    ------
    FlixpyError
        If ``name`` is not a valid Matlab identifier.
    """
    import scipy.io

    name = check_matlab_identifier(name, "MAT-file variable name")

    def cell(labels):
        c = np.empty((len(labels), 1), dtype=object)
        for i, x in enumerate(labels):
            c[i, 0] = _comment(x)
        return c

    struct = {"A": system.A, "B": system.B, "C": system.C, "D": system.D,
              "title": _comment(system.title), "InputName": cell(system.inputs),
              "StateName": cell(system.states), "OutputName": cell(system.outputs)}
    buf = io.BytesIO()
    scipy.io.savemat(buf, {name: struct}, format="5", do_compression=False, oned_as="column")
    data = bytearray(buf.getvalue())
    data[:116] = MAT_HEADER_TEXT.ljust(116, b" ")
    return bytes(data)


def matrix_to_ascii(matrix: Matrix) -> str:
    """The text of an ASCII matrix file that ``load NAME -ascii`` reads.

    One matrix row per line, each element as ``%.16e`` (17 significant
    digits, exact for doubles) preceded by three blanks, like Matlab's
    ``save -ascii -double``.

    Parameters
    ----------
    matrix : Matrix

    Returns
    -------
    str

    Raises
    ------
    FlixpyError
        For an empty (0 x k or k x 0) matrix: an empty ASCII file is not
        read back by Octave (``file seems to be empty``) and cannot carry
        the shape.
    """
    r, c = matrix.shape
    if r == 0 or c == 0:
        raise FlixpyError(f"matrix {matrix.name} is empty ({r} X {c}); an ASCII "
                          f"matrix file cannot hold an empty matrix")
    return "".join("".join("   %.16e" % v for v in row) + "\n"
                   for row in matrix.values.tolist())


def matrix_to_mat(matrix: Matrix) -> bytes:
    """The bytes of a binary MAT-file holding ``matrix`` as variable ``NAME``.

    Level-5 MAT-file (Matlab 5 to R2006a format, read by every Matlab since
    and by Octave's ``load``), written by :func:`scipy.io.savemat`
    uncompressed; the matrix is stored as a real double ``r x c`` array, so
    ``load NAME`` (no ``-ascii``) gives the same variable ``NAME`` as the
    ASCII file does with ``-ascii``.  Values are bit-exact; empty matrices
    keep their shape.  The header text is fixed (no creation date), so the
    same matrix always gives the same bytes.

    Parameters
    ----------
    matrix : Matrix

    Returns
    -------
    bytes

    Raises
    ------
    FlixpyError
        If the name is not a valid Matlab identifier.
    """
    import scipy.io

    name = check_matlab_identifier(matrix.name, "matrix name")
    buf = io.BytesIO()
    scipy.io.savemat(buf, {name: np.asarray(matrix.values, dtype=float)}, format="5",
                     do_compression=False, oned_as="column")
    data = bytearray(buf.getvalue())
    data[:116] = MAT_HEADER_TEXT.ljust(116, b" ")
    return bytes(data)


def matrix_filename(name: str) -> str:
    """File name for the ASCII export of the matrix ``name``: ``NAME.mat``."""
    return check_matlab_identifier(name, "matrix name") + ".mat"


def export_files(ds, sf, out_dir, mat_format: str = "ascii") -> list[tuple[Path, bytes]]:
    """The files a CONVERT TO MATLAB FORMAT dataset asks for, not yet written.

    Parameters
    ----------
    ds : flixpy.datasets.MatlabConversion
        ``ds.what`` is ``"System"`` (``ds.title`` is the system title,
        ``ds.filename`` the m-file name) or ``"Matrix"`` (``ds.matrix_name``
        names the matrix).
    sf : flixpy.systems_file.SystemsFile
    out_dir : str or path-like
        Folder for the files.  An m-file name with a folder part is taken
        relative to it; a name that is absolute, contains ``..`` or resolves
        outside it (through a symbolic link) is refused.
    mat_format : {"ascii", "binary"}, optional
        How a matrix is written: the ASCII ``NAME.mat`` of ``load NAME
        -ascii`` (default, the seed's scripts) or a binary MAT-file
        ``NAME.mat`` for plain ``load NAME`` (:func:`matrix_to_mat`).
        Systems are m-functions either way; with ``"binary"`` also a
        MAT-file ``<m-file name>.mat`` holding a struct
        (:func:`system_to_mat`).

    Returns
    -------
    list of (Path, bytes)
        Each target path with its full content (text files UTF-8, LF line
        ends).

    Raises
    ------
    FlixpyError
        Located at the dataset: unknown system or matrix, bad names, a
        file outside ``out_dir`` (at the file name's line).
    """
    if mat_format not in MAT_FORMATS:
        raise FlixpyError(f"Matlab matrix format must be 'ascii' or 'binary', not {mat_format!r}")
    out_dir = Path(out_dir)
    what = (ds.what or "").strip().lower()
    try:
        if what == "system":
            if not ds.filename:
                raise FlixpyError("no m-file name: a System conversion needs the "
                                  "m-file name on its 4th line")
            system = sf.system(ds.title)
            try:
                data = system_to_mfile(system, ds.filename,
                                       origin=sf.path.name if sf.path else None).encode("utf-8")
            except FlixpyError as e:            # the name: at its line
                raise e.located(line=ds.filename_line or None) from None
            rel = Path(ds.filename)
            if rel.suffix != ".m":
                rel = rel.with_name(rel.name + ".m")
            target = _inside(out_dir / rel, out_dir, ds.filename, "m-file name",
                             ds.filename_line or None)
            if mat_format == "binary":
                system = sf.system(ds.title)
                return [(target, data), (target.with_suffix(".mat"),
                                         system_to_mat(system, _function_name(ds.filename)))]
        elif what == "matrix":
            if not ds.matrix_name:
                raise FlixpyError("no matrix name: expected 'Matrix NAME'")
            mat = sf.matrix(ds.matrix_name)
            name = matrix_filename(mat.name)
            target = _inside(out_dir / name, out_dir, name, "matrix file", ds.what_line or None)
            data = (matrix_to_mat(mat) if mat_format == "binary"
                    else matrix_to_ascii(mat).encode("utf-8"))
        else:
            raise FlixpyError(f"expected 'System' or 'Matrix NAME', found {ds.what!r}")
    except FlixpyError as e:
        raise e.located(**ds.where) from None
    return [(target, data)]


def _inside(target: Path, out_dir: Path, given: str, what: str, line: int | None) -> Path:
    """``target`` if it stays inside ``out_dir`` (no absolute name, no ``..``,
    no symbolic link leading out: :func:`flixpy.transaction.check_inside`);
    else the error at ``line``."""
    from ..transaction import check_inside

    try:
        return check_inside(target, out_dir, given, what)
    except FlixpyError as e:
        raise e.located(line=line) from None


def export(ds, sf, out_dir, mat_format: str = "ascii") -> list[Path]:
    """Run a CONVERT TO MATLAB FORMAT dataset: write the files of
    :func:`export_files`.

    Parameters
    ----------
    ds : flixpy.datasets.MatlabConversion
    sf : flixpy.systems_file.SystemsFile
    out_dir : str or path-like
        Folder for the files (created if needed).
    mat_format : {"ascii", "binary"}, optional
        See :func:`export_files`.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    FlixpyError
        Located at the dataset: unknown system or matrix, bad names, a file
        that cannot be written.
    """
    from ..transaction import Transaction

    files = export_files(ds, sf, out_dir, mat_format)
    t = Transaction()
    for target, data in files:
        if not target.parent.is_dir():
            t.make_folder(target.parent, parents=True)
        t.add(target, data)
    try:
        t.commit()
    except FlixpyError as e:
        raise e.located(**ds.where) from None
    return [target for target, _ in files]


def run(d, ctx) -> None:
    """The program of a CONVERT TO MATLAB FORMAT dataset (see :mod:`flixpy.programs`):
    the system or matrix is checked now; the file is written (:func:`export`)
    after the systems file, so that a failed run writes nothing."""
    if d.what == "System":
        ctx.system(d.title)
    else:
        ctx.matrix(d.matrix_name)
    ctx.export(d)
