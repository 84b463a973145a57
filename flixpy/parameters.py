"""Parameters of the typed datasets: one number of one dataset, by name.

A dispersion analysis draws values for the vehicle's uncertain numbers, a
tuner varies the gains and filters of a flight control system; both need to
find a number in a dataset, read it and make a copy of the dataset with it
changed.  This module does that and nothing else.  A dispersion names the
number the way the documentation names it -- a dataset by kind and title, a
field by its printed name (``docs/dispersions.md`` lists them)::

    >>> from flixpy.parameters import resolve, apply
    >>> p = resolve(inp, "flight vehicle", None, "slosh LOX damping")
    >>> p.get(vehicle)                       # 0.01
    >>> new = p.set(vehicle, 0.002)          # a copy; vehicle is unchanged
    >>> apply(inp, [(p, 0.002), (q, -139.5)])  # one new dataset per dataset touched

The tuner (:mod:`flixpy.tuning.params`) names its numbers in the tune
file's own words (``gain = "Km_q"``, ``{block = 2, input = 5}``, a filter
block) and finds and sets them here: :func:`wiring_gains` (the wiring
lines a label or a place addresses, with the rule both syntaxes share) and
:func:`coefficient` (a block's coefficient).

A :class:`Parameter` is plain data (paths into the dataclass, no
functions), so it can be sent to worker processes with the datasets.  Values
are in the units of the input file (degrees, ft, lb, slug, ...).
Changing a value never edits text and never changes the dataset it is
given: the containers on the way to the number are copied
(``dataclasses.replace`` for the dataclasses, copies of the lists, dicts
and arrays).

Addressable fields, per kind (names matched without case):

* flight vehicle: ``mass g Re``, ``Ixx Iyy Izz Ixy Ixz Iyz``, ``Xcg Ycg
  Zcg``, ``Mach Vo Qbar Altitude``, ``Vo_dot Ax Ay Az``, ``alpha beta
  alpha_dot beta_dot``, ``Phi_o Thet_o Psi_o Po Qo Ro``, ``Sref MAC span``,
  ``Xmrc Ymrc Zmrc Partial_rho/Partial_H``, every aero coefficient by its
  printed name (``Cm_alfa``, ``Cz_alf``, ...); ``engine K FIELD`` with FIELD
  one of ``thrust thrust_max Dyn Dzn Dymax Dzmax mass inertia arm Xgimb
  Ygimb Zgimb``; ``slosh NAME FIELD`` (NAME as the slosh line begins,
  ``LOX``, or its number) with FIELD one of ``mass Wy Wz frequency
  damping_y damping_z damping Xsl Ysl Zsl`` (``frequency`` and ``damping``
  set the y and z values together and need them equal).
* modal data: ``mode K frequency``, ``mode K damping``, ``mode K gen_mass``,
  ``mode K shape LOCATION COMPONENT`` (LOCATION as the modal data writes it,
  COMPONENT one of ``phi_x phi_y phi_z sigma_x sigma_y sigma_z``).
* actuator: ``Kav Kact Kt R Ie Be Kb Kl Tc Kdpf Kfb``, and ``bandwidth``: the
  position loop's corner ``Kav Kact Kfb`` (rad/s, rigid load), set by
  scaling ``Kact``.
* transfer functions: ``gain NAME`` (a wiring line whose comment starts with
  NAME, e.g. ``Km_q``), ``block K from input J``, ``block K from block J``,
  ``output K from block J`` (the gain of that wiring line), ``block K numer
  J`` and ``block K denom J`` (the J-th coefficient as written, highest power
  first).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass

import numpy as np

from . import datasets as ds
from .errors import FlixpyError, did_you_mean

__all__ = ["Parameter", "resolve", "apply", "fields", "dataset_class", "DISPERSIBLE", "KIND_ALIASES", "WIRING",
           "wiring_label", "wiring_gains", "coefficient"]

#: The dataset classes whose numbers can be addressed, by kind name.
DISPERSIBLE = {cls.KIND: cls for cls in (ds.FlightVehicle, ds.ModalData, ds.HydraulicActuatorB,
                                         ds.TransferFunctions)}
#: Other names of a kind that a dispersion line may use.
KIND_ALIASES = {"transfer function": "transfer functions"}

# A path is a tuple of steps: ("attr", name), ("index", i) or ("key", k).
_VEHICLE_SCALARS = {
    "mass": ("mass_slug", "positive"), "g": ("gravity_ftps2", "any"),
    "re": ("earth_radius_ft", "nonnegative"), "mach": ("mach", "nonnegative"),
    "vo": ("velocity_ftps", "any"), "qbar": ("qbar_psf", "nonnegative"),
    "altitude": ("altitude_ft", "any"), "vo_dot": ("vdot_ftps2", "any"),
    "alpha": ("alpha_deg", "any"), "beta": ("beta_deg", "any"),
    "alpha_dot": ("alpha_dot_dps", "any"), "beta_dot": ("beta_dot_dps", "any"),
    "sref": ("sref_ft2", "nonnegative"), "mac": ("cbar_ft", "nonnegative"),
    "span": ("span_ft", "nonnegative"), "partial_rho/partial_h": ("drho_dh", "any"),
}
_VEHICLE_VECTORS = {
    "inertia_slugft2": (("Ixx", "positive"), ("Iyy", "positive"), ("Izz", "positive"),
                        ("Ixy", "any"), ("Ixz", "any"), ("Iyz", "any")),
    "cg_ft": (("Xcg", "any"), ("Ycg", "any"), ("Zcg", "any")),
    "accel_ftps2": (("Ax", "any"), ("Ay", "any"), ("Az", "any")),
    "euler_deg": (("Phi_o", "any"), ("Thet_o", "any"), ("Psi_o", "any")),
    "rates_dps": (("Po", "any"), ("Qo", "any"), ("Ro", "any")),
    "mrc_ft": (("Xmrc", "any"), ("Ymrc", "any"), ("Zmrc", "any")),
}
_VEHICLE_PRINTED = ("mass", "g", "Re", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz", "Xcg", "Ycg", "Zcg",
                    "Mach", "Vo", "Qbar", "Altitude", "Vo_dot", "Ax", "Ay", "Az", "alpha", "beta",
                    "alpha_dot", "beta_dot", "Phi_o", "Thet_o", "Psi_o", "Po", "Qo", "Ro", "Sref",
                    "MAC", "span", "Xmrc", "Ymrc", "Zmrc", "Partial_rho/Partial_H")
_ENGINE = {"thrust": ("thrust_nominal_lb", None, "nonnegative"),
           "thrust_max": ("thrust_max_lb", None, "nonnegative"),
           "dyn": ("mount_pitch_deg", None, "any"), "dzn": ("mount_yaw_deg", None, "any"),
           "dymax": ("max_pitch_deg", None, "nonnegative"), "dzmax": ("max_yaw_deg", None, "nonnegative"),
           "mass": ("mass_slug", None, "nonnegative"), "inertia": ("inertia_slugft2", None, "nonnegative"),
           "arm": ("arm_ft", None, "any"), "xgimb": ("gimbal_ft", 0, "any"),
           "ygimb": ("gimbal_ft", 1, "any"), "zgimb": ("gimbal_ft", 2, "any")}
_ENGINE_PRINTED = ("thrust", "thrust_max", "Dyn", "Dzn", "Dymax", "Dzmax", "mass", "inertia", "arm",
                   "Xgimb", "Ygimb", "Zgimb")
_SLOSH = {"mass": (("mass_slug",), "positive"), "wy": (("freq_y_1g_rps",), "positive"),
          "wz": (("freq_z_1g_rps",), "positive"),
          "frequency": (("freq_y_1g_rps", "freq_z_1g_rps"), "positive"),
          "damping_y": (("damping_y",), "nonnegative"), "damping_z": (("damping_z",), "nonnegative"),
          "damping": (("damping_y", "damping_z"), "nonnegative"),
          "xsl": (("location_ft", 0), "any"), "ysl": (("location_ft", 1), "any"),
          "zsl": (("location_ft", 2), "any")}
_SLOSH_PRINTED = ("mass", "Wy", "Wz", "frequency", "damping_y", "damping_z", "damping", "Xsl", "Ysl",
                  "Zsl")
_MODE = {"frequency": ("freq_rps", "positive"), "damping": ("damping", "nonnegative"),
         "gen_mass": ("gen_mass_slug", "positive")}
_SHAPE_COMPONENTS = ("phi_x", "phi_y", "phi_z", "sigma_x", "sigma_y", "sigma_z")
_ACTUATOR = {"kav": "Kav", "kact": "Kact", "kt": "Kt", "r": "R", "ie": "Ie", "be": "Be", "kb": "Kb",
             "kl": "Kl", "tc": "Tc", "kdpf": "Kdpf", "kfb": "Kfb"}
_ACTUATOR_DOMAIN = {"Kt": "positive", "Ie": "positive", "Kl": "positive", "Tc": "nonnegative",
                    "Be": "nonnegative", "Kb": "nonnegative"}


@dataclass(frozen=True)
class Parameter:
    """One number of one dataset, resolved by :func:`resolve`.

    Attributes
    ----------
    cls : type
        The dataset class (``datasets.FlightVehicle``, ...).
    title : str
        The dataset's title.
    name : str
        The field as the documentation names it (``"slosh LOX damping"``).
    paths : tuple
        Where the number is in the dataset; ``set`` writes every path (the y
        and z damping of a slosh mode), ``get`` reads the first.
    domain : str
        ``"any"``, ``"positive"`` or ``"nonnegative"``: the values the
        program accepts; :meth:`set` refuses others.
    derived : str
        ``""`` for a stored number; ``"actuator bandwidth"`` for the
        actuator's ``Kav Kact Kfb``.
    """

    cls: type
    title: str
    name: str
    paths: tuple
    domain: str = "any"
    derived: str = ""

    @property
    def key(self) -> tuple[str, str]:
        """(kind, title) of the dataset it belongs to."""
        return self.cls.KIND, self.title

    @property
    def label(self) -> str:
        """``kind 'title' name``, as messages show it."""
        return f"{self.cls.KIND} '{self.title}' {self.name}"

    def get(self, d: ds.Dataset) -> float:
        """The value in dataset ``d``."""
        if self.derived == "actuator bandwidth":
            return float(d.Kav * d.Kact * d.Kfb)
        return float(_get(d, self.paths[0]))

    def set(self, d: ds.Dataset, value: float) -> ds.Dataset:
        """A copy of ``d`` with this value; ``d`` is not changed.

        Raises
        ------
        FlixpyError
            If the value is not finite or outside the field's domain
            (a mass must be positive, a damping ratio not negative).
        """
        value = float(value)
        if not math.isfinite(value):
            raise FlixpyError(f"{self.name} = {value}: not a finite number")
        if self.domain == "positive" and not value > 0:
            raise FlixpyError(f"{self.name} = {value:.6g}: must be positive")
        if self.domain == "nonnegative" and not value >= 0:
            raise FlixpyError(f"{self.name} = {value:.6g}: must not be negative")
        if self.derived == "actuator bandwidth":
            gain = d.Kav * d.Kfb
            if gain == 0:
                raise FlixpyError(f"{self.name}: Kav Kfb is zero, the bandwidth cannot be set")
            return dataclasses.replace(d, Kact=value / gain)
        for path in self.paths:
            d = _set(d, path, value)
        return d


def _get(obj, path):
    for how, k in path:
        obj = getattr(obj, k) if how == "attr" else obj[k]
    return obj


def _set(obj, path, value):
    if not path:
        return value
    (how, k), rest = path[0], path[1:]
    if how == "attr":
        return dataclasses.replace(obj, **{k: _set(getattr(obj, k), rest, value)})
    if isinstance(obj, np.ndarray):
        new = obj.astype(float, copy=True)
    else:
        new = dict(obj) if how == "key" else list(obj)
    new[k] = _set(obj[k], rest, value)
    return new


def _norm(text: str) -> str:
    return " ".join(str(text).split()).lower()


def dataset_class(kind: str, *, line=None, file=None) -> type:
    """The dataset class of a kind name (``"flight vehicle"``; without case)."""
    k = _norm(kind)
    k = KIND_ALIASES.get(k, k)
    if k in DISPERSIBLE:
        return DISPERSIBLE[k]
    raise FlixpyError(f"'{kind}': no numbers of this kind of dataset can be addressed"
                      + did_you_mean(k, list(DISPERSIBLE)), file=file, line=line)


def fields(d: ds.Dataset) -> list[str]:
    """Every addressable field name of dataset ``d`` (see the module docstring)."""
    if isinstance(d, ds.FlightVehicle):
        out = list(_VEHICLE_PRINTED)
        out += [n for names in ds.AeroCoefficients.NAMES.values() for n in names]
        out += [f"engine {k} {f}" for k in range(1, len(d.engines) + 1) for f in _ENGINE_PRINTED]
        out += [f"slosh {s.name} {f}" for s in d.slosh for f in _SLOSH_PRINTED]
        return out
    if isinstance(d, ds.ModalData):
        out = [f"mode {m.number} {f}" for m in d.modes for f in _MODE]
        out += [f"mode {m.number} shape {loc} {c}" for m in d.modes for loc in m.shapes
                for c in _SHAPE_COMPONENTS]
        return out
    if isinstance(d, ds.HydraulicActuatorB):
        return list(_ACTUATOR.values()) + ["bandwidth"]
    if isinstance(d, ds.TransferFunctions):
        lines = [(sec, g) for sec in WIRING for g in getattr(d, sec)]
        out = [f"gain {wiring_label(g)}" for _, g in lines if wiring_label(g)]
        out += [_place_name(sec, g) for sec, g in lines]
        for b in d.blocks:
            out += [f"block {b.number} numer {j}" for j in range(1, len(b.numerator) + 1)]
            out += [f"block {b.number} denom {j}" for j in range(1, len(b.denominator) + 1)]
        return out
    return []


def resolve(inp, kind: str, title: str | None, field: str, *, line=None, file=None) -> Parameter:
    """The parameter that ``kind 'title' field`` addresses in an input file.

    Parameters
    ----------
    inp : InputFile
        The parsed input file (:func:`flixpy.inp.parse_file`; a
        :class:`~flixpy.runner.Rebuilder` has it as ``rb.inp``).
    kind : str
        A dataset kind (``"flight vehicle"``, ``"modal data"``,
        ``"actuator"``, ``"transfer functions"``).
    title : str or None
        The dataset's title; None: the file's only dataset of that kind.
    field : str
        A field name (module docstring, ``docs/dispersions.md``).
    line, file : optional
        Where the address was written, for the error message.

    Raises
    ------
    FlixpyError
        One located line: an unknown kind, no or several datasets of that
        kind, or a field the dataset does not have (with the close names).
    """
    cls = dataset_class(kind, line=line, file=file)
    hits = [d for d in inp.datasets if isinstance(d, cls)
            and (title is None or d.title == " ".join(title.split()))]
    if not hits:
        what = f"no {cls.KIND} dataset" + (f" titled '{title}'" if title is not None else "")
        raise FlixpyError(f"{what} in {inp.name}" + did_you_mean(title or "", inp.titles(cls.KIND),
                                                                  none="the file has none"),
                          file=file, line=line)
    if len(hits) > 1:
        raise FlixpyError(f"{inp.name} has {len(hits)} {cls.KIND} datasets: give the title in quotes "
                          "(" + ", ".join(f"'{d.title}'" for d in hits) + ")", file=file, line=line)
    d = hits[0]
    try:
        return _resolve_field(d, field)
    except FlixpyError as exc:
        raise exc.located(file=file, line=line) from None


def _unknown(d, field, detail=""):
    return FlixpyError(f"{d.KIND} '{d.title}' has no field '{field}'{detail}"
                       + did_you_mean(field, fields(d)))


def _resolve_field(d, field: str) -> Parameter:
    f = _norm(field)
    if isinstance(d, ds.FlightVehicle):
        return _vehicle_field(d, field, f)
    if isinstance(d, ds.ModalData):
        return _modal_field(d, field, f)
    if isinstance(d, ds.HydraulicActuatorB):
        if f == "bandwidth":
            return Parameter(type(d), d.title, "bandwidth", (), "positive", "actuator bandwidth")
        if f in _ACTUATOR:
            name = _ACTUATOR[f]
            return Parameter(type(d), d.title, name, ((("attr", name),),),
                             _ACTUATOR_DOMAIN.get(name, "any"))
        raise _unknown(d, field)
    return _tf_field(d, field, f)


def _vehicle_field(d, field, f) -> Parameter:
    P = type(d)
    if f in _VEHICLE_SCALARS:
        attr, dom = _VEHICLE_SCALARS[f]
        name = next(n for n in _VEHICLE_PRINTED if n.lower() == f)
        return Parameter(P, d.title, name, ((("attr", attr),),), dom)
    for attr, comps in _VEHICLE_VECTORS.items():
        for i, (name, dom) in enumerate(comps):
            if name.lower() == f:
                return Parameter(P, d.title, name, ((("attr", attr), ("index", i)),), dom)
    for group, names in ds.AeroCoefficients.NAMES.items():
        for name in names:
            if name.lower() == f:
                return Parameter(P, d.title, name, ((("attr", "aero"), ("attr", group), ("key", name)),))
    m = re.fullmatch(r"engine\s*(?:no:?\s*)?(\d+)\s+(\S+)", f)
    if m:
        k, what = int(m.group(1)), m.group(2)
        if not 1 <= k <= len(d.engines):
            raise FlixpyError(f"{d.KIND} '{d.title}': no engine {k} (it has {len(d.engines)})")
        if what not in _ENGINE:
            raise _unknown(d, field, f": an engine's fields are {', '.join(_ENGINE_PRINTED)}")
        attr, idx, dom = _ENGINE[what]
        path = (("attr", "engines"), ("index", k - 1), ("attr", attr))
        if idx is not None:
            path += (("index", idx),)
        name = next(n for n in _ENGINE_PRINTED if n.lower() == what)
        return Parameter(P, d.title, f"engine {k} {name}", (path,), dom)
    m = re.fullmatch(r"slosh\s+(\S+)\s+(\S+)", " ".join(field.split()), re.I)
    if m:
        who, what = m.group(1).lower(), m.group(2).lower()
        idx = next((i for i, s in enumerate(d.slosh) if s.name.lower() == who), None)
        if idx is None and who.isdigit() and 1 <= int(who) <= len(d.slosh):
            idx = int(who) - 1
        if idx is None:
            raise FlixpyError(f"{d.KIND} '{d.title}': no slosh mode '{m.group(1)}'"
                              + did_you_mean(who, [s.name for s in d.slosh], none="it has none"))
        if what not in _SLOSH:
            raise _unknown(d, field, f": a slosh mode's fields are {', '.join(_SLOSH_PRINTED)}")
        attrs, dom = _SLOSH[what]
        s = d.slosh[idx]
        base = (("attr", "slosh"), ("index", idx))
        if len(attrs) == 2 and isinstance(attrs[1], int):
            paths = (base + (("attr", attrs[0]), ("index", attrs[1])),)
        else:
            values = {a: getattr(s, a) for a in attrs}
            if len(set(values.values())) > 1:
                raise FlixpyError(f"{d.KIND} '{d.title}': slosh {s.name} {what}: the y and z values "
                                  f"differ ({', '.join(f'{a} = {v:g}' for a, v in values.items())}); "
                                  "address each of them")
            paths = tuple(base + (("attr", a),) for a in attrs)
        name = next(n for n in _SLOSH_PRINTED if n.lower() == what)
        return Parameter(P, d.title, f"slosh {s.name} {name}", paths, dom)
    raise _unknown(d, field)


def _modal_field(d, field, f) -> Parameter:
    m = re.fullmatch(r"mode\s*#?\s*(\d+)\s+(.+)", f)
    if not m:
        raise _unknown(d, field)
    k, what = int(m.group(1)), m.group(2)
    idx = next((i for i, mode in enumerate(d.modes) if mode.number == k), None)
    if idx is None:
        raise FlixpyError(f"{d.KIND} '{d.title}': no mode {k} (it has {len(d.modes)})")
    base = (("attr", "modes"), ("index", idx))
    if what in _MODE:
        attr, dom = _MODE[what]
        return Parameter(type(d), d.title, f"mode {k} {what}", (base + (("attr", attr),),), dom)
    s = re.fullmatch(r"shape\s+(.+)\s+(\S+)", what)
    if s:
        loc, comp = s.group(1), s.group(2)
        written = re.fullmatch(r".*?shape\s+(.+)\s+\S+", " ".join(field.split()), re.I)
        shown = written.group(1) if written else loc
        shapes = d.modes[idx].shapes
        key = next((name for name in shapes if _norm(name) == loc), None)
        if key is None:
            raise FlixpyError(f"{d.KIND} '{d.title}': mode {k} has no shape at '{shown}'"
                              + did_you_mean(shown, list(shapes), none="it has none"))
        if comp not in _SHAPE_COMPONENTS:
            raise FlixpyError(f"{d.KIND} '{d.title}': '{comp}' is not a shape component (one of "
                              + ", ".join(_SHAPE_COMPONENTS) + ")")
        path = base + (("attr", "shapes"), ("key", key), ("index", _SHAPE_COMPONENTS.index(comp)))
        return Parameter(type(d), d.title, f"mode {k} shape {key} {comp}", (path,))
    raise _unknown(d, field, f": a mode's fields are frequency, damping, gen_mass and "
                             "shape LOCATION COMPONENT")


def _tf_field(d, field, f) -> Parameter:
    m = re.fullmatch(r"gain\s+(\S+)", f)
    if m:
        hits = wiring_gains(d, label=m.group(1))
        if not hits:
            raise _unknown(d, field, " (no wiring line's comment starts with that name)")
        if len(hits) > 1:
            raise FlixpyError(f"{d.KIND} '{d.title}': {len(hits)} wiring lines are named "
                              f"'{m.group(1)}'; address one by its numbers (block K from input J)")
        return hits[0][1]
    m = re.fullmatch(r"(block|output)\s*#?\s*(\d+)\s+from\s+(input|block)\s*#?\s*(\d+)", f)
    if m:
        sec = next((s for s, ends in WIRING.items() if ends == (m.group(1), m.group(3))), None)
        if sec is None:
            raise _unknown(d, field, ": a system output comes only from a block")
        hits = wiring_gains(d, place=(sec, int(m.group(2)), int(m.group(4))))
        if not hits:
            raise _unknown(d, field, " (no such wiring line)")
        if len(hits) > 1:
            raise FlixpyError(f"{d.KIND} '{d.title}': {field}: {len(hits)} wiring lines connect "
                              "these; the gains add, address one by its comment (gain NAME)")
        return hits[0][1]
    m = re.fullmatch(r"block\s*#?\s*(\d+)\s+(numer|denom)\s+(\d+)", f)
    if m:
        return coefficient(d, int(m.group(1)), m.group(2), int(m.group(3)))
    raise _unknown(d, field)


# ------------------------------------------------------------------ transfer functions
#: The wiring sections of a transfer-function dataset: what a line of each
#: feeds and where it comes from (``block K from input J``, ...).
WIRING = {"from_inputs": ("block", "input"), "from_blocks": ("block", "block"),
          "to_outputs": ("output", "block")}


def wiring_label(g: ds.Gain3) -> str:
    """The label of a wiring line: the first word after its gain (``Km_q`` of
    ``2  5  -0.3  Km_q pitch rate``, also when commas separate the numbers);
    ``""`` when the line has none."""
    words = g.comment.split()
    return words[0] if words else ""


def _place_name(section: str, g: ds.Gain3) -> str:
    feeds, source = WIRING[section]
    return f"{feeds} {g.to} from {source} {g.source}"


def wiring_gains(d: ds.TransferFunctions, *, label: str | None = None,
                 place: tuple[str, int, int] | None = None) -> list[tuple[ds.Gain3, Parameter]]:
    """The wiring lines of ``d`` that a label or a place addresses, with their gains.

    Parameters
    ----------
    d : TransferFunctions
    label : str, optional
        A wiring line's label (:func:`wiring_label`), matched without case.
    place : (section, to, source), optional
        A section of :data:`WIRING` and the line's two numbers
        (``("from_inputs", 2, 5)``: block 2 from input 5).

    Returns
    -------
    list of (Gain3, Parameter)
        Every line addressed, in the file's order, and the parameter of its
        gain, named ``gain LABEL`` (by label) or ``block 2 from input 5``
        (by place).  Empty when none is; more than one when the address is
        ambiguous (gains of lines that connect the same ends add): the
        caller says so in the words of its syntax.
    """
    if (label is None) == (place is None):
        raise TypeError("give a label or a place")
    out = []
    for sec in WIRING:
        for i, g in enumerate(getattr(d, sec)):
            if label is not None:
                hit = wiring_label(g).lower() == label.lower()
            else:
                hit = (sec, g.to, g.source) == tuple(place)
            if hit:
                name = f"gain {wiring_label(g)}" if label is not None else _place_name(sec, g)
                out.append((g, Parameter(type(d), d.title, name,
                                         ((("attr", sec), ("index", i), ("attr", "gain")),))))
    return out


def coefficient(d: ds.TransferFunctions, block: int, which: str, j: int) -> Parameter:
    """The ``j``-th coefficient (1-based, highest power first, as written) of
    the numerator (``which = "numer"``) or denominator (``"denom"``) of block
    number ``block``.

    Raises
    ------
    FlixpyError
        No such block, or fewer coefficients than ``j``.
    """
    idx = next((i for i, b in enumerate(d.blocks) if b.number == block), None)
    if idx is None:
        raise FlixpyError(f"{d.KIND} '{d.title}': no block {block}")
    attr = {"numer": "numerator", "denom": "denominator"}[which]
    coeffs = getattr(d.blocks[idx], attr)
    if not 1 <= j <= len(coeffs):
        raise FlixpyError(f"{d.KIND} '{d.title}': block {block} {which} has {len(coeffs)} "
                          f"coefficients, not {j}")
    return Parameter(type(d), d.title, f"block {block} {which} {j}",
                     ((("attr", "blocks"), ("index", idx), ("attr", attr), ("index", j - 1)),))


def apply(inp, assignments) -> list[ds.Dataset]:
    """The datasets of ``inp`` with values assigned, one copy per dataset touched.

    Parameters
    ----------
    inp : InputFile
        Where the datasets come from (``rb.inp`` of a Rebuilder).
    assignments : iterable of (Parameter, float)
        Applied in order; several may address one dataset.

    Returns
    -------
    list of Dataset
        The replacements, for :meth:`flixpy.runner.Rebuilder.build`.
    """
    changed: dict[tuple[str, str], ds.Dataset] = {}
    for p, value in assignments:
        d = changed.get(p.key) or inp.find(p.cls, p.title)
        if d is None:
            raise FlixpyError(f"no {p.cls.KIND} dataset titled '{p.title}' in {inp.name}")
        try:
            changed[p.key] = p.set(d, value)
        except FlixpyError as exc:
            raise exc.located(kind=p.cls.KIND, title=p.title) from None
    return list(changed.values())
