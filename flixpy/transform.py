"""Transformers: from lark parse trees to the typed datasets.

Each dataset kind has a grammar (its class's ``GRAMMAR``) whose terminals
are line shapes, and a :class:`DatasetTransformer` subclass naming the
dataset class it builds (``DATASET``), with a table describing the line
shapes for error messages (``DESCRIBE``); it reads the fields of each line
and builds the dataset object of :mod:`flixpy.datasets`.  Defining the
subclass registers it in :data:`TRANSFORMERS`.  Counts that the grammar
cannot see (``Number of Gyros : 3`` followed by two gyro lines) are checked
here.
"""

from __future__ import annotations

import re

import numpy as np
from lark import Token, Transformer
from lark.exceptions import VisitError

from . import datasets as ds
from .errors import FlixpyError, InputError
from .fortran import NUMBER
from .limits import MAX_CASES, MAX_FREQUENCIES, check_size
from .linelexer import integer, number, numbers, parse_lines, size
from .parameters import DISPERSIBLE, KIND_ALIASES
from .physics.tvc import ENGINE_TYPES
from .transaction import check_output_name

__all__ = ["build_dataset", "batch_keywords", "batch_kind", "DatasetTransformer", "TRANSFORMERS",
           "RETAIN"]

#: Dataset class -> its transformer (every :class:`DatasetTransformer` subclass).
TRANSFORMERS: dict[type, type] = {}


def _after_colon(tok: Token) -> str:
    """The values of a ``label : values`` line: the text after the last colon."""
    return str(tok).rsplit(":", 1)[1].strip()


def _label(tok: Token) -> str:
    return " ".join(str(tok).rsplit(":", 1)[0].split())


class DatasetTransformer(Transformer):
    """Base of the transformers: a subclass names the dataset class it builds
    (``DATASET``) and describes its grammar's line terminals (``DESCRIBE``:
    terminal name -> what the line looks like, for "expected ..." messages).
    Its ``start`` rule callback returns the dataset; :meth:`common` gives the
    fields every dataset has."""

    DATASET: type | None = None
    DESCRIBE: dict[str, str] = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.__dict__.get("DATASET") is not None:
            TRANSFORMERS[cls.DATASET] = cls

    def __init__(self, raw, filename):
        super().__init__()
        self.raw = raw
        self.filename = filename

    def common(self) -> dict:
        r = self.raw
        return dict(title=r.title, file=self.filename, line=r.line, comments=list(r.comments),
                    end_line=r.end_line)

    def err(self, message: str, line: int | None) -> InputError:
        return InputError(message, line=line)

    def definitions(self, dataset_noun: str) -> dict:
        """The body's ``Definitions of Inputs/Outputs`` blocks, ``{what: (line,
        count, labels)}``; ``Definitions of States`` is refused."""
        defs = self.raw.definitions
        if "States" in defs:
            raise self.err(f"Definitions of States is not used in {dataset_noun}", defs["States"][0])
        return defs


# ---------------------------------------------------------------------------- batch
#: The batch keyword that keeps a matrix of the previous systems file (not a kind).
RETAIN = "Retain Matrix"


def batch_keywords() -> dict[str, str]:
    """Batch keyword as printed -> the ``KIND`` it runs (``"retain"`` for
    :data:`RETAIN`), from the ``BATCH_KEYWORDS`` of every kind."""
    out = {RETAIN: "retain"}
    for cls in ds.KINDS:
        out.update((kw, cls.KIND) for kw in cls.BATCH_KEYWORDS)
    return out


def batch_kind(keyword: str) -> str | None:
    """The kind a batch keyword runs: matched without case and blank runs, and
    a keyword may be cut short to 9 characters or more (``System Modificat``)."""
    kw = " ".join(keyword.lower().split())
    for printed, kind in batch_keywords().items():
        canon = " ".join(printed.lower().split())
        if kw == canon or (len(kw) >= 9 and canon.startswith(kw)):
            return kind
    return None


class BatchT(DatasetTransformer):
    DATASET = ds.Batch
    DESCRIBE = {"STEP": "a 'Keyword : Title' line"}

    def step(self, items):
        tok = items[0]
        keyword, title = str(tok).split(":", 1)
        kind = batch_kind(keyword)
        if kind is None:
            raise self.err(f"unknown batch keyword '{keyword.strip()}' "
                           f"(known: {', '.join(batch_keywords())})", tok.line)
        title = " ".join(title.split())
        if not title:
            raise self.err(f"'{keyword.strip()}': expected a title after ':'", tok.line)
        return ds.BatchStep(keyword=" ".join(keyword.split()), kind=kind, title=title, line=tok.line)

    def start(self, items):
        return ds.Batch(steps=list(items), **self.common())


# --------------------------------------------------------------------- flight vehicle
def _vec(values, n, what, line):
    return np.array(numbers(values, what, line, count=n))


class VehicleT(DatasetTransformer):
    DATASET = ds.FlightVehicle
    DESCRIBE = {
        "TEXT_LINE": "the flags line (e.g. 'Body Axes Output, Attitude=Rate Integral') or the modal-data title",
        "MASS": "the 'Vehicle Mass ... : m g Re' line",
        "INERTIA": "the 'Moments and products of Inertias ... : Ixx Iyy Izz Ixy Ixz Iyz' line",
        "CG": "the 'CG location ... : Xcg Ycg Zcg' line",
        "FLIGHT": "the 'Vehicle Mach Number, Velocity, Dynamic Pressure, Altitude' line",
        "ACCEL": "the 'Inertial Acceleration Vo_dot, Sensed Body Axes Accelerations' line",
        "ANGLES": "the 'Angles of Attack and Sideslip' line",
        "ATTITUDE": "the 'Vehicle Attitude Euler Angles ..., Body Rates' line",
        "DISTURBANCE": "the 'Wind Gust ... : Gust AZ EL' line",
        "SURFACE": "the 'Surface Reference Area, Mean Aerodynamic Chord, Wing Span' line",
        "MRC": "the 'Aero Moment Reference Center' line",
        "AERO_X": "the aero force line 'Along -X'", "AERO_Y": "the aero force line 'Along Y'",
        "AERO_Z": "the aero force line 'Along Z'", "AERO_ROLL": "the aero moment line 'Roll:'",
        "AERO_PITCH": "the aero moment line 'Pitch:'", "AERO_YAW": "the aero moment line 'Yaw :'",
        "N_ENGINES": "the 'Number of Thruster Engines ... : N WITH/NO TWD' line",
        "ENGINE": "a 'TVC Engine No: k ... : NAME TYPE' line",
        "THRUST": "the 'Engine Nominal Thrust, and Maximum Thrust' line",
        "MOUNT": "the 'Mounting Angles ..., Maximum Deflections' line",
        "ENGINE_MASS": "the 'Eng Mass, Inertia about Gimbal, Moment Arm' line",
        "GIMBAL": "the 'Gimbal location ...' line",
        "N_GYROS": "'Number of Gyros'", "GYRO": "a 'Gyro No k ...' line",
        "N_ACCELEROMETERS": "'Number of Accelerometers'", "ACCELEROMETER": "an 'Acceleromet No k ...' line",
        "N_VANES": "'Number of Vane Sensors'", "VANE": "a 'Vane No k ...' line",
        "N_SLOSH": "'Number of Slosh Modes'", "SLOSH": "a '<NAME> Slosh Mass ...' line",
        "N_BENDING": "'Number of Bending Modes'",
    }
    ATTITUDE_FLAGS = {"attitude=rate integral": "rate integral", "attitude=euler angles": "euler",
                      "attitude=euler": "euler"}
    AXES_FLAGS = {"body axes output": "body", "stability axes output": "stability"}
    ENGINE_TYPE_OF = {t.lower(): t for t in ENGINE_TYPES}   # the spelling in the file is free

    def flags(self, items):
        tok = items[0]
        out = {"flags": [], "attitude": "euler", "axes": "body"}
        for part in str(tok).split(","):
            flag = " ".join(part.split())
            if not flag:
                continue
            key = re.sub(r"\s*=\s*", "=", flag.lower())
            if key in self.ATTITUDE_FLAGS:
                out["attitude"] = self.ATTITUDE_FLAGS[key]
            elif key in self.AXES_FLAGS:
                out["axes"] = self.AXES_FLAGS[key]
            else:
                raise self.err(f"unknown flag '{flag}' in the flags line (known: Body Axes Output, "
                               "Stability Axes Output, Attitude=Rate Integral, Attitude=Euler Angles)", tok.line)
            out["flags"].append(flag)
        return out

    def trim(self, t):
        m, g, re_ = numbers(_after_colon(t[0]), "vehicle mass line", t[0].line, names=("mass", "g", "Re"))
        inertia = _vec(_after_colon(t[1]), 6, "inertia line (Ixx Iyy Izz Ixy Ixz Iyz)", t[1].line)
        cg = _vec(_after_colon(t[2]), 3, "CG line (Xcg Ycg Zcg)", t[2].line)
        mach, v, q, h = numbers(_after_colon(t[3]), "flight condition line", t[3].line,
                                names=("Mach", "Vo", "Qbar", "Altitude"))
        acc = numbers(_after_colon(t[4]), "acceleration line", t[4].line, names=("Vo_dot", "Ax", "Ay", "Az"))
        ang = numbers(_after_colon(t[5]), "angles line", t[5].line,
                      names=("alpha", "beta", "alpha_dot", "beta_dot"))
        att = numbers(_after_colon(t[6]), "attitude line", t[6].line,
                      names=("Phi_o", "Thet_o", "Psi_o", "Po", "Qo", "Ro"))
        dist = self._disturbance(t[7])
        s, c, b = numbers(_after_colon(t[8]), "reference area line", t[8].line, names=("Sref", "MAC", "span"))
        mrc = numbers(_after_colon(t[9]), "moment reference center line", t[9].line,
                      names=("Xmrc", "Ymrc", "Zmrc", "Partial_rho/Partial_H"))
        if m <= 0:
            raise self.err(f"vehicle mass must be positive, found {m}", t[0].line)
        fields_of_line = (("mass_slug", "gravity_ftps2", "earth_radius_ft"), ("inertia_slugft2",),
                          ("cg_ft",), ("mach", "velocity_ftps", "qbar_psf", "altitude_ft"),
                          ("vdot_ftps2", "accel_ftps2"),
                          ("alpha_deg", "beta_deg", "alpha_dot_dps", "beta_dot_dps"),
                          ("euler_deg", "rates_dps"), ("disturbance",), ("sref_ft2", "cbar_ft", "span_ft"),
                          ("mrc_ft", "drho_dh"))
        lines = {name: tok.line for tok, names in zip(t, fields_of_line) for name in names}
        return dict(value_lines=lines, mass_slug=m, gravity_ftps2=g, earth_radius_ft=re_, inertia_slugft2=inertia, cg_ft=cg,
                    mach=mach, velocity_ftps=v, qbar_psf=q, altitude_ft=h, vdot_ftps2=acc[0],
                    accel_ftps2=np.array(acc[1:]), alpha_deg=ang[0], beta_deg=ang[1],
                    alpha_dot_dps=ang[2], beta_dot_dps=ang[3], euler_deg=np.array(att[:3]),
                    rates_dps=np.array(att[3:]), disturbance=dist, sref_ft2=s, cbar_ft=c, span_ft=b,
                    mrc_ft=np.array(mrc[:3]), drho_dh=mrc[3])

    def _disturbance(self, tok):
        text = _after_colon(tok)
        parts = text.split(None, 1)
        word = parts[0].lower() if parts else "none"
        rest = parts[1] if len(parts) > 1 else ""
        if word == "gust":
            az, el = numbers(rest, "gust line", tok.line, names=("azimuth", "elevation"))
            return ds.Disturbance(kind="gust", azimuth_deg=az, elevation_deg=el, line=tok.line)
        if word == "force":
            v = numbers(rest, "force disturbance line", tok.line, names=("ux", "uy", "uz", "x", "y", "z"))
            return ds.Disturbance(kind="force", direction=np.array(v[:3]), location_ft=np.array(v[3:]),
                                  line=tok.line)
        if word == "torque":
            v = numbers(rest, "torque disturbance line", tok.line, names=("ux", "uy", "uz"))
            return ds.Disturbance(kind="torque", direction=np.array(v), line=tok.line)
        if word in ("none", "no"):
            return ds.Disturbance(kind="none", line=tok.line)
        raise self.err(f"disturbance line: expected 'Gust AZ EL', 'Force ux uy uz x y z', "
                       f"'Torque ux uy uz' or 'None', found '{text}'", tok.line)

    def aero(self, t):
        groups, lines = {}, {}
        for tok, (group, names) in zip(t, ds.AeroCoefficients.NAMES.items()):
            vals = numbers(_after_colon(tok), f"aero {group} coefficients", tok.line, names=names)
            groups[group] = dict(zip(names, vals))
            lines[f"aero.{group}"] = tok.line
        return {"aero": ds.AeroCoefficients(**groups), "value_lines": lines}

    def engine(self, t):
        head = t[0]
        m = re.match(r"TVC\s+Engine\s+No\s*:?\s*(\d+)", str(head), re.I)
        words = _after_colon(head).split()
        if len(words) < 2 or words[-1].lower() not in self.ENGINE_TYPE_OF:
            raise self.err(f"engine line: expected 'NAME TYPE' after ':' with TYPE one of "
                           f"{', '.join(ENGINE_TYPES)}, found '{_after_colon(head)}'", head.line)
        thrust = numbers(_after_colon(t[1]), "engine thrust line", t[1].line, names=("nominal", "maximum"))
        mount = numbers(_after_colon(t[2]), "mounting angles line", t[2].line,
                        names=("Dyn", "Dzn", "Dymax", "Dzmax"))
        mass = numbers(_after_colon(t[3]), "engine mass line", t[3].line, names=("mass", "inertia", "arm"))
        gimbal = _vec(_after_colon(t[4]), 3, "gimbal location line", t[4].line)
        return integer(m.group(1), "engine number", head.line), ds.Engine(
            name=" ".join(words[:-1]), type=self.ENGINE_TYPE_OF[words[-1].lower()],
            thrust_nominal_lb=thrust[0], thrust_max_lb=thrust[1], mount_pitch_deg=mount[0],
            mount_yaw_deg=mount[1], max_pitch_deg=mount[2], max_yaw_deg=mount[3], mass_slug=mass[0],
            inertia_slugft2=mass[1], arm_ft=mass[2], gimbal_ft=gimbal, line=head.line)

    def engines(self, t):
        head, blocks = t[0], t[1:]
        words = _after_colon(head).split()
        if not words:
            raise self.err("expected the number of engines after ':'", head.line)
        n = integer(words[0], "number of engines", head.line)
        flag = " ".join(words[1:]).upper()
        if flag not in ("", "WITH TWD", "NO TWD"):
            raise self.err(f"expected 'WITH TWD' or 'NO TWD' after the number of engines, found '{flag}'",
                           head.line)
        self._count(n, blocks, "Number of Thruster Engines", "engine blocks", head.line)
        for k, (number_, eng) in enumerate(blocks, start=1):
            if number_ != k:
                raise self.err(f"engine blocks out of order: expected 'TVC Engine No: {k}', found No: {number_}",
                               eng.line)
        return {"twd": flag == "WITH TWD", "engines": [e for _, e in blocks]}

    def _count(self, n, items, what, noun, line):
        if n != len(items):
            raise self.err(f"{what} = {n}, but {len(items)} {noun} follow", line)

    def _counted(self, t, what, noun, make):
        if not t:
            return []
        head, lines = t[0], t[1:]
        n = integer(_after_colon(head), what, head.line)
        self._count(n, lines, what, noun, head.line)
        return [make(tok) for tok in lines]

    def gyros(self, t):
        def make(tok):
            words = _after_colon(tok).split(None, 2)
            if len(words) < 3 or words[0].capitalize() not in ("Roll", "Pitch", "Yaw") \
                    or words[1].capitalize() not in ("Attitude", "Rate"):
                raise self.err("gyro line: expected '(Roll|Pitch|Yaw) (Attitude|Rate) x y z' after ':', "
                               f"found '{_after_colon(tok)}'", tok.line)
            return ds.Gyro(axis=words[0].capitalize(), kind=words[1].capitalize(),
                           location_ft=_vec(words[2], 3, "gyro location", tok.line), line=tok.line)
        return {"gyros": self._counted(t, "Number of Gyros", "gyro lines", make)}

    def accelerometers(self, t):
        def make(tok):
            words = _after_colon(tok).split(None, 2)
            axis = words[0][0].upper() if words else ""
            kinds = {"pos": "Position", "vel": "Velocity", "acc": "Acceleration"}
            kind = kinds.get(words[1][:3].lower()) if len(words) > 1 else None
            if len(words) < 3 or axis not in "XYZ" or not re.fullmatch(r"[XYZxyz](-?axis)?", words[0]) \
                    or kind is None:
                raise self.err("accelerometer line: expected '(X|Y|Z)-axis (Position|Velocity|Acceler) x y z' "
                               f"after ':', found '{_after_colon(tok)}'", tok.line)
            return ds.Accelerometer(axis=axis, kind=kind,
                                    location_ft=_vec(words[2], 3, "accelerometer location", tok.line),
                                    line=tok.line)
        return {"accelerometers": self._counted(t, "Number of Accelerometers", "accelerometer lines", make)}

    def vanes(self, t):
        def make(tok):
            return ds.Vane(location_ft=_vec(_after_colon(tok), 3, "vane location", tok.line), line=tok.line)
        return {"vanes": self._counted(t, "Number of Vane Sensors", "vane lines", make)}

    def slosh(self, t):
        def make(tok):
            name = str(tok).split()[0]
            vals = numbers(_after_colon(tok), f"{name} slosh line", tok.line)
            if len(vals) == 7:
                m, wy, wz, z, x, y, zz = vals
                zy = zz_ = z
                loc = (x, y, zz)
            elif len(vals) == 8:
                m, wy, wz, zy, zz_, x, y, zl = vals
                loc = (x, y, zl)
            else:
                raise self.err(f"{name} slosh line: expected 7 values (mass, Wy, Wz, zeta, Xsl, Ysl, Zsl) "
                               f"or 8 (with zeta-y and zeta-z), found {len(vals)}", tok.line)
            if m <= 0 or wy <= 0 or wz <= 0:
                raise self.err(f"{name} slosh line: mass and frequencies must be positive", tok.line)
            return ds.SloshMode(name=name, mass_slug=m, freq_y_1g_rps=wy, freq_z_1g_rps=wz,
                                damping_y=zy, damping_z=zz_, location_ft=np.array(loc), line=tok.line)
        return {"slosh": self._counted(t, "Number of Slosh Modes", "slosh lines", make)}

    def bending(self, t):
        if not t:
            return {}
        head = t[0]
        n = integer(_after_colon(head), "Number of Bending Modes", head.line)
        if n > 0 and len(t) < 2:
            raise self.err(f"Number of Bending Modes = {n}: expected the title of the modal data "
                           "on the next line", head.line)
        if n == 0 and len(t) > 1:
            raise self.err("Number of Bending Modes = 0, but a modal-data title follows", t[1].line)
        out = {"n_bending": n, "value_lines": {"n_bending": head.line}}
        if n > 0:
            out["modal_title"] = ds.Ref(" ".join(str(t[1]).split()), t[1].line)
        return out

    def start(self, items):
        fields, lines = {}, {}
        for part in items:
            lines.update(part.pop("value_lines", {}))
            fields.update(part)
        return ds.FlightVehicle(**self.common(), **fields, value_lines=lines)


# ------------------------------------------------------------------------ modal data
class ModalT(DatasetTransformer):
    DATASET = ds.ModalData
    DESCRIBE = {"N_MODES": "'Number of Modes : n'",
                "MODE_HEADER": "a 'MODE # k ... : frequency damping generalized-mass' line",
                "SHAPE": "a mode-shape line 'LOCATION : 6 values'"}

    def mode(self, t):
        head = t[0]
        k = integer(re.match(r"MODE\s*(?:#\s*)?(\d+)", str(head), re.I).group(1), "mode number", head.line)
        w, z, mg = numbers(_after_colon(head), f"mode {k}", head.line,
                           names=("frequency", "damping", "generalized mass"))
        if w <= 0 or mg <= 0:
            raise self.err(f"mode {k}: frequency and generalized mass must be positive", head.line)
        shapes = {}
        for tok in t[1:]:
            loc = _label(tok)
            if loc in shapes:
                raise self.err(f"mode {k}: location '{loc}' given twice", tok.line)
            shapes[loc] = np.array(numbers(_after_colon(tok), f"mode {k} shape at '{loc}'", tok.line,
                                           names=("phi_x", "phi_y", "phi_z", "sigma_x", "sigma_y", "sigma_z")))
        return ds.FlexMode(number=k, freq_rps=w, damping=z, gen_mass_slug=mg, shapes=shapes, line=head.line)

    def start(self, t):
        head, modes = t[0], t[1:]
        n = integer(_after_colon(head), "Number of Modes", head.line)
        if n != len(modes):
            raise self.err(f"Number of Modes = {n}, but {len(modes)} MODE blocks follow", head.line)
        for k, mode in enumerate(modes, start=1):
            if mode.number != k:
                raise self.err(f"modes out of order: expected MODE # {k}, found # {mode.number}", mode.line)
        return ds.ModalData(modes=modes, **self.common())


# -------------------------------------------------------------------------- actuator
class ActuatorT(DatasetTransformer):
    DATASET = ds.HydraulicActuatorB
    DESCRIBE = {"COLUMN_HEADER": "the 'Symbol Parameter Description (Units) Value' line",
                "PARAMETER": "a parameter line 'SYMBOL description (units) value'"}
    SYMBOLS = ("C(s)", "Kav", "Kact", "Kt", "R", "Ie", "Be", "Kb", "Kl", "Tc", "Kdpf", "Kfb")
    SUPPORTED = ("HYDRAULIC TYPE B",)

    def parameter(self, t):
        return t[0]

    def start(self, items):
        atype = " ".join(self.raw.header_extra.split()).upper()
        if atype not in self.SUPPORTED:
            raise self.err(f"actuator type '{atype or '(none)'}' is not supported "
                           f"(supported: {', '.join(self.SUPPORTED)})", self.raw.line)
        params = [t for t in items if isinstance(t, Token) and t.type == "PARAMETER"]
        got, lines = {}, {}
        lookup = {s.lower(): s for s in self.SYMBOLS}
        for tok in params:
            sym = str(tok).split()[0]
            canon = lookup.get(sym.lower())
            if canon is None:
                raise self.err(f"unknown actuator parameter '{sym}' (expected: {', '.join(self.SYMBOLS)})", tok.line)
            if canon in got:
                raise self.err(f"actuator parameter {canon} given twice (first on line {lines[canon]})", tok.line)
            words = str(tok).split()
            if canon == "C(s)":
                tail = []
                for w in reversed(words[1:]):
                    if not NUMBER.match(w):
                        break
                    tail.insert(0, w)
                if not tail:
                    raise self.err("C(s) line: expected the compensator order as the last value", tok.line)
                got[canon] = [number(w, "C(s)", tok.line) for w in tail]
            else:
                got[canon] = number(words[-1], f"actuator parameter {canon}", tok.line)
            lines[canon] = tok.line
        missing = [s for s in self.SYMBOLS if s not in got]
        if missing:
            raise self.err(f"actuator parameters missing: {', '.join(missing)}", self.raw.end_line)
        comp = got.pop("C(s)")
        order = comp[0]
        if order != int(order) or order < 0:
            raise self.err(f"C(s): compensator order must be 0, 1 or 2, found {order}", lines["C(s)"])
        return ds.HydraulicActuatorB(actuator_type=atype, compensator_order=int(order),
                                     compensator_coefficients=comp[1:], **got, **self.common())


# ------------------------------------------------------------------ transfer functions
class TransferFunctionsT(DatasetTransformer):
    DATASET = ds.TransferFunctions
    DESCRIBE = {"DOMAIN": "the time domain line 'Continuous'",
                "BLOCK_HEADER": "a block header 'TF. Block # k ... Order of Numer, Denom= n d'",
                "NUMER": "a 'Numer c ... c' line", "DENOM": "a 'Denom c ... c' line",
                "FROM_INPUT_HEADER": "'Block #, from Input #, Gain'",
                "FROM_BLOCK_HEADER": "'Block #, from Block #, Gain'",
                "TO_OUTPUT_HEADER": "'Outpt #, from Block #, Gain'",
                "SEPARATOR": "a dotted separator line", "TRIPLE": "a 'to from gain' line"}

    def domain(self, t):
        return ("domain", " ".join(str(t[0]).split()))

    def block(self, t):
        head, num, den = t
        m = re.match(r"TF\.?\s*Block\s*(?:#\s*)?(\d+)(?!\d)(.*?)Order\s+of\s+Numer\s*(?:,\s*)?Denom\s*=?(.*)$",
                     str(head), re.I)
        if not m:
            raise self.err("block header: expected 'TF. Block # k ... Order of Numer, Denom= n d'", head.line)
        k = size(m.group(1), "block number", head.line)
        orders = numbers(m.group(3), f"block {k} orders", head.line, names=("numerator order", "denominator order"))
        n, d = (int(o) for o in orders)
        if n != orders[0] or d != orders[1] or n < 0 or d < 0:
            raise self.err(f"block {k}: orders must be whole numbers >= 0", head.line)
        check_size(max(n, d), f"block {k} order", head.line)
        # coefficients of powers of s: any finite double (the realization checks its own overflow)
        numer = numbers(str(num)[5:], f"block {k} numerator", num.line, bound=None)
        denom = numbers(str(den)[5:], f"block {k} denominator", den.line, count=d + 1, bound=None)
        if len(numer) not in (n + 1, d + 1):
            raise self.err(f"block {k} numerator: expected {d + 1} coefficients (padded to the denominator) "
                           f"or {n + 1}, found {len(numer)}", num.line)
        if len(numer) == d + 1 and any(c != 0.0 for c in numer[:d - n]):
            raise self.err(f"block {k} numerator: order is {n} but a coefficient of a higher power is not zero",
                           num.line)
        if denom[0] == 0.0:
            raise self.err(f"block {k} denominator: the leading coefficient (s^{d}) is zero", den.line)
        return ds.TFBlock(number=k, numerator=numer, denominator=denom,
                          comment=" ".join(m.group(2).split()), line=head.line)

    def triple(self, t):
        tok = t[0]
        parts = re.split(r"[,\s]+", str(tok).strip())
        to = size(parts[0], "wiring line index", tok.line)
        src = size(parts[1], "wiring line index", tok.line)
        gain = number(parts[2], "wiring line gain", tok.line)
        if to < 1 or src < 1:
            raise self.err(f"wiring line: indices must be 1 or more, found {to} {src}", tok.line)
        return ds.Gain3(to=to, source=src, gain=gain, line=tok.line, comment=" ".join(parts[3:]))

    def from_inputs(self, t):
        return ("from_inputs", t[1:])

    def from_blocks(self, t):
        return ("from_blocks", t[1:])

    def to_outputs(self, t):
        return ("to_outputs", t[1:])

    def separator(self, t):
        return None

    def start(self, items):
        out = ds.TransferFunctions(**self.common())
        for item in items:
            if isinstance(item, ds.TFBlock):
                out.blocks.append(item)
            elif isinstance(item, tuple):
                key, value = item
                if key == "domain":
                    out.domain = value
                else:
                    getattr(out, key).extend(value)
        defs = self.definitions("a transfer-function dataset")
        if "Inputs" in defs:
            out.input_labels = defs["Inputs"][2]
        if "Outputs" in defs:
            out.output_labels = defs["Outputs"][2]
        return out


# ---------------------------------------------------------------- system modification
class ModificationT(DatasetTransformer):
    DATASET = ds.SystemModification
    DESCRIBE = {"OPERATION": "the operation line 'TRUNCATE OR REORDER THE SYSTEM INPUTS, STATES, AND OUTPUTS'",
                "EXTRACT": "an 'Extract Inputs|States|Outputs : i j k' line"}

    def extract(self, t):
        tok = t[0]
        m = re.match(r"Extract\s+(Inputs|States|Outputs)\s*:(.*)$", str(tok), re.I)
        what = m.group(1).lower()
        idx = []
        for w in re.split(r"[,\s]+", m.group(2).strip()):
            if w:
                i = integer(w, f"Extract {what.capitalize()}", tok.line)
                if i < 1:
                    raise self.err(f"Extract {what.capitalize()}: indices start at 1, found {i}", tok.line)
                idx.append(i)
        if not idx:
            raise self.err(f"Extract {what.capitalize()}: expected at least one index", tok.line)
        return what, idx, tok.line

    def start(self, items):
        out = ds.SystemModification(**self.common())
        line, old = self.raw.extra_titles[0]
        out.old = ds.Ref(old, line)
        out.operation = " ".join(str(items[0]).split())
        for what, idx, line in items[1:]:
            if getattr(out, what) is not None:
                raise self.err(f"Extract {what.capitalize()} given twice", line)
            setattr(out, what, idx)
            setattr(out, f"{what}_line", line)
        return out


# --------------------------------------------------------------------- interconnection
class InterconnectionT(DatasetTransformer):
    """The line syntax is the grammar's: each terminal's named groups are the
    fields read here (``tok.fields``)."""

    DATASET = ds.Interconnection
    DESCRIBE = {"TITLES_HEADER": "'Titles of Systems to be Combined'",
                "TITLE_LINE": "a 'Title k <system title>' line",
                "SIN_HEADER": "'SYSTEM INPUTS TO SUBSYSTEM k'",
                "SOUT_HEADER": "'SYSTEM OUTPUTS FROM SUBSYSTEM k'",
                "LINK_HEADER": "'SUBSYSTEM NO k GOES TO SUBSYSTEM NO m'",
                "VIA": "a 'Via Matrix +NAME' line",
                "SIN": "'System Input i to Subsystem k, Input j, Gain= g'",
                "SOUT": "'System Output o from Subsystem k, Output j, Gain= g'",
                "LINK": "'Subsystem k, Output j to Subsystem m, Input i, Gain= g'"}

    #: the numbered fields of each line shape, named as the line writes them (for messages)
    FIELD_NAMES = {"TITLE_LINE": {"k": "Title"},
                   "SIN": {"i": "System Input", "k": "Subsystem", "j": "Input"},
                   "SOUT": {"o": "System Output", "k": "Subsystem", "j": "Output"},
                   "LINK": {"k": "Subsystem", "j": "Output", "m": "Subsystem", "i": "Input"}}

    def _index(self, tok, name) -> int:
        """A numbered field of the line: a subsystem number or a signal index."""
        what = self.FIELD_NAMES.get(tok.type, {}).get(name, "SUBSYSTEM")
        return size(tok.fields[name], what, tok.line)

    def subsystem(self, t):
        tok = t[0]
        return self._index(tok, "k"), ds.Ref(" ".join(tok.fields["title"].split()), tok.line)

    def _connection(self, tok, source, dest):
        f = tok.fields
        return ds.Connection(source=self._index(tok, source), dest=self._index(tok, dest),
                             gain=number(f["gain"], "gain", tok.line), line=tok.line)

    def sin(self, t):
        return self._index(t[0], "k"), self._connection(t[0], "i", "j")

    def sout(self, t):
        return self._index(t[0], "k"), self._connection(t[0], "j", "o")

    def link(self, t):
        return (self._index(t[0], "k"), self._index(t[0], "m")), self._connection(t[0], "j", "i")

    def via(self, t):
        f = t[0].fields
        return ("via", -1.0 if f["sign"] == "-" else 1.0, ds.Ref(f["name"], t[0].line))

    def _section(self, kind, t):
        head = t[0]
        f = head.fields
        sec = ds.Section(kind=kind, subsystem=self._index(head, "k"),
                         to_subsystem=self._index(head, "m") if f.get("m") else None,
                         comment=" ".join(f["comment"].split()), line=head.line)
        for item in t[1:]:
            if isinstance(item, tuple) and item[0] == "via":
                sec.via_sign, sec.via = item[1], item[2]
                continue
            key, conn = item
            expect = (sec.subsystem, sec.to_subsystem) if kind == "link" else sec.subsystem
            if key != expect:
                names = {"inputs": "subsystem", "outputs": "subsystem", "link": "subsystems"}
                raise self.err(f"connection to {names[kind]} {key} under the section header for "
                               f"{names[kind]} {expect} (line {head.line})", conn.line)
            sec.connections.append(conn)
        return sec

    def inputs_section(self, t):
        return self._section("inputs", t)

    def outputs_section(self, t):
        return self._section("outputs", t)

    def link_section(self, t):
        return self._section("link", t)

    def start(self, items):
        out = ds.Interconnection(**self.common())
        for item in items[1:]:
            if isinstance(item, tuple):
                k, ref = item
                if k != len(out.subsystems) + 1:
                    raise self.err(f"expected 'Title {len(out.subsystems) + 1}', found 'Title {k}'", ref.line)
                out.subsystems.append(ref)
            else:
                out.sections.append(item)
        K = len(out.subsystems)
        for sec in out.sections:
            for k in (sec.subsystem, sec.to_subsystem):
                if k is not None and not 1 <= k <= K:
                    raise self.err(f"subsystem {k} does not exist (there are {K}: Title 1..{K})", sec.line)
        defs = self.definitions("an interconnection dataset")
        for what, attr in (("Inputs", "input"), ("Outputs", "output")):
            if what in defs:
                line, n, labels = defs[what]
                setattr(out, f"{attr}_labels", labels)
                setattr(out, f"n_{attr}s", n)
                setattr(out, f"{attr}s_line", line)
            else:
                kind = "inputs" if what == "Inputs" else "outputs"
                secs = [s for s in out.sections if s.kind == kind]
                if any(s.via is not None for s in secs):
                    raise self.err(f"Definitions of {what} is needed: the system {kind} come through "
                                   "Via Matrix, which does not fix their number", self.raw.end_line)
                setattr(out, f"n_{attr}s", max((c.source if kind == "inputs" else c.dest
                                                for s in secs for c in s.connections), default=0))
        return out


# -------------------------------------------------------------------------------- LQR
class LQRT(DatasetTransformer):
    DATASET = ds.LQRDesign
    DESCRIBE = {"PLANT": "'Plant Model Used to Design the Control System from: <title>'",
                "CRITERION": "the criterion line 'Criteria Optimization Output is Matrix C'",
                "Q_WEIGHT": "'State Penalty Weight (Qc) is Matrix: NAME TITLE'",
                "R_WEIGHT": "'Control Penalty Weight (Rc) is Matrix: NAME TITLE'",
                "METHOD": "the method line 'Continuous LQR Solution Using Laub Method'",
                "GAIN": "'LQR State-Feedback Control Gain Matrix NAME TITLE'"}

    def _name_title(self, text, tok, what):
        words = text.split(None, 1)
        if not words or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", words[0]):
            raise self.err(f"{what}: expected a matrix name (letters, digits, _) then its title, found '{text}'",
                           tok.line)
        return words[0], " ".join(words[1].split()) if len(words) > 1 else ""

    def start(self, t):
        plant, crit, q, r, method, gain = t
        title = " ".join(str(plant).split(":", 1)[1].split())
        if not title:
            raise self.err("expected the plant system title after ':'", plant.line)
        qn, qt = self._name_title(str(q).split(":", 1)[1].strip(), q, "state weight")
        rn, rt = self._name_title(str(r).split(":", 1)[1].strip(), r, "control weight")
        gtext = re.split(r"Gain\s+Matrix", str(gain), maxsplit=1, flags=re.I)[1].strip()
        gn, gt = self._name_title(gtext, gain, "gain matrix")
        return ds.LQRDesign(plant=ds.Ref(title, plant.line), criterion=" ".join(str(crit).split()),
                            q_name=ds.Ref(qn, q.line), q_title=qt, r_name=ds.Ref(rn, r.line), r_title=rt,
                            method=" ".join(str(method).split()), gain_name=gn, gain_title=gt or gn,
                            gain_line=gain.line, **self.common())


# ------------------------------------------------------------------------ mixing logic
class MixingT(DatasetTransformer):
    DATASET = ds.MixingLogic
    DESCRIBE = {"NAME_LINE": "the matrix name (one word, e.g. TVC)",
                "TEXT_LINE": "the flight-vehicle title",
                "DIRECTION": "a control direction line such as 'Q-dot Pitch Acceleration About Y Axis'"}

    def vehicle_title(self, t):
        return ds.Ref(" ".join(str(t[0]).split()), t[0].line)

    def direction(self, t):
        tok = t[0]
        words = str(tok).split(None, 1)
        return words[0], words[1].strip() if len(words) > 1 else "", tok.line

    def start(self, items):
        name, vehicle, dirs = items[0], items[1], items[2:]
        return ds.MixingLogic(matrix_name=str(name).strip(), vehicle=vehicle,
                              directions=[(c, d) for c, d, _ in dirs], directions_line=dirs[0][2],
                              direction_lines=[line for _, _, line in dirs],
                              **self.common())


# ---------------------------------------------------------------------- Matlab export
class MatlabT(DatasetTransformer):
    DATASET = ds.MatlabConversion
    DESCRIBE = {"SYSTEM_LINE": "'System' (then the m-file name)", "MATRIX_LINE": "'Matrix NAME'",
                "FILENAME": "the m-file name"}

    def system(self, t):
        what, fname = t
        name = str(fname).strip()
        self._inside_output_folder(name, "m-file name", fname.line)
        if not name.endswith(".m"):             # Matlab calls only a lower-case .m
            raise self.err(f"expected an m-file name ending in .m, found '{name}'", fname.line)
        return ds.MatlabConversion(what="System", filename=name, what_line=what.line,
                                   filename_line=fname.line, **self.common())

    def matrix(self, t):
        what = t[0]
        name = str(what).split()[1]
        fname = str(t[1]).strip() if len(t) > 1 else ""
        if fname:
            self._inside_output_folder(fname, "file name", t[1].line)
        return ds.MatlabConversion(what="Matrix", matrix_name=name, filename=fname, what_line=what.line,
                                   filename_line=t[1].line if fname else 0, **self.common())

    def _inside_output_folder(self, name: str, what: str, line: int) -> None:
        try:
            check_output_name(name, what)
        except FlixpyError as exc:
            raise self.err(exc.message, line) from None


# ---------------------------------------------------------------------------- dispatch
def build_dataset(raw, filename: str) -> ds.Dataset:
    """Parse the body of a raw dataset and build its typed dataset."""
    transformer = TRANSFORMERS[raw.cls]
    tree = parse_lines(raw.cls.GRAMMAR, raw.body, transformer.DESCRIBE, raw.end_line)
    try:
        return transformer(raw, filename).transform(tree)
    except VisitError as exc:        # lark wraps errors raised in callbacks
        if isinstance(exc.orig_exc, FlixpyError):
            raise exc.orig_exc from None
        raise


# -------------------------------------------------------------------- dispersion
_DNUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][+-]?\d+)?"
_DVAL = rf"({_DNUM})\s*(%?)"
_UNIFORM = re.compile(rf"(uniform|vertex)\s+{_DVAL}\s*(?:,|\s|\.\.|to)\s*{_DVAL}", re.I)
_SYMMETRIC = re.compile(rf"(uniform|vertex)\s+(?:\+-|±|\+/-)\s*({_DNUM})\s*(%?)", re.I)
_NORMAL = re.compile(rf"normal\s+(1|3)?\s*sigma\s*=?\s*{_DVAL}"
                     rf"(?:\s*,?\s*truncated\s+(?:at\s+)?({_DNUM})\s*sigma)?", re.I)
# the kinds flixpy.parameters addresses, and their other names (the longest first)
_DISPERSIBLE = re.compile("(" + "|".join(re.escape(k) for k in sorted([*DISPERSIBLE, *KIND_ALIASES], key=len,
                                                                      reverse=True))
                          + r")(?=[\s']|$)", re.I)


class DispersionT(DatasetTransformer):
    DATASET = ds.Dispersion
    DESCRIBE = {
        "INPUT_FILE": "the 'Input File : PATH' line (the .Inp file to rebuild, relative to this file)",
        "SYSTEM": "the 'System to Analyse : TITLE' line",
        "CLOSURE": "'Loop Closure : +1' (or -1)",
        "CASES": "'Number of Cases : N'",
        "SEED": "'Base Seed : S'",
        "REQUIREMENTS": "'Requirements File : PATH'",
        "TARGET": "'Target Probability, Confidence : p c'",
        "FREQUENCIES": "'Frequency Points : N'",
        "PARAMETER": "a parameter line \"KIND ['TITLE'] FIELD : DISTRIBUTION\"",
    }
    KINDS = tuple(DISPERSIBLE)

    def setting(self, t):
        return t[0]

    def parameter(self, t):
        tok = t[0]
        text = " ".join(str(tok).split())
        head, dist = (part.strip() for part in text.rsplit(":", 1))
        m = _DISPERSIBLE.match(head)
        if not m:
            raise self.err(f"'{head[:40]}': expected a parameter line \"KIND ['TITLE'] FIELD : "
                           f"DISTRIBUTION\" with KIND one of {', '.join(self.KINDS)}", tok.line)
        kind = m.group(1).lower()
        kind = KIND_ALIASES.get(kind, kind)
        rest, title = head[m.end():].strip(), None
        if rest.startswith("'"):
            end = rest.find("'", 1)
            if end < 0:
                raise self.err("the dataset title has no closing quote (')", tok.line)
            title, rest = " ".join(rest[1:end].split()), rest[end + 1:].strip()
        if not rest:
            raise self.err("expected a field name before ':' (docs/dispersions.md lists them)", tok.line)
        p = ds.DispersedParameter(kind=kind, title=title, field=rest, distribution="",
                                  text=text, line=tok.line)
        self._distribution(p, dist, tok.line)
        return p

    def _distribution(self, p, dist, line):
        def val(num, pct, what):
            v = number(num, what, line)
            return v / 100.0 if pct else v

        m = _UNIFORM.fullmatch(dist)
        if m:
            if bool(m.group(3)) != bool(m.group(5)):
                raise self.err(f"'{dist}': give both ends in % (relative) or neither (absolute)", line)
            p.distribution, p.relative = m.group(1).lower(), bool(m.group(3))
            p.low, p.high = val(m.group(2), m.group(3), "low end"), val(m.group(4), m.group(5), "high end")
            if not p.low < p.high:
                raise self.err(f"'{dist}': the low end must be below the high end", line)
            return
        m = _SYMMETRIC.fullmatch(dist)
        if m:
            p.distribution, p.relative = m.group(1).lower(), bool(m.group(3))
            h = abs(val(m.group(2), m.group(3), "half-width"))
            if h == 0:
                raise self.err(f"'{dist}': the half-width must not be zero", line)
            p.low, p.high = -h, h
            return
        m = _NORMAL.fullmatch(dist)
        if m:
            p.distribution, p.relative = "normal", bool(m.group(3))
            s = val(m.group(2), m.group(3), "sigma")
            if not s > 0:
                raise self.err(f"'{dist}': sigma must be positive", line)
            p.sigma = s / 3.0 if m.group(1) == "3" else s
            if m.group(4) is not None:
                t = number(m.group(4), "truncation", line)
                if not t > 0:
                    raise self.err(f"'{dist}': the truncation must be a positive number of sigmas", line)
                p.truncation = t
            return
        raise self.err(f"'{dist}': expected a distribution 'uniform LOW HIGH', 'uniform +-H', "
                       "'normal sigma S [truncated at T sigma]', 'normal 3sigma S ...', "
                       "'vertex LOW HIGH' or 'vertex +-H' (numbers with % are relative)", line)

    def start(self, items):
        out = ds.Dispersion(**self.common())
        seen: dict[str, int] = {}
        for tok in items:
            if isinstance(tok, ds.DispersedParameter):
                out.parameters.append(tok)
                continue
            kind, value, line = tok.type, _after_colon(tok), tok.line
            if kind in seen:
                raise self.err(f"'{_label(tok)}' given twice (first on line {seen[kind]})", line)
            seen[kind] = line
            if not value:
                raise self.err(f"'{_label(tok)}': expected a value after ':'", line)
            self._keyword(out, kind, value, line)
        out.keyword_lines = seen
        randoms = [p for p in out.parameters if p.distribution != "vertex"]
        if randoms and not out.n_cases:
            raise self.err("'Number of Cases : N' is needed for the Monte Carlo parameters",
                           randoms[0].line)
        if randoms and out.seed is None:
            raise self.err("'Base Seed : S' is needed for the Monte Carlo parameters, so that every "
                           "case can be drawn again", randoms[0].line)
        if not randoms and out.n_cases > 1:
            raise self.err("Number of Cases: there are only vertex parameters (every corner is one "
                           "case); remove the line or disperse a parameter", seen["CASES"])
        out.n_cases = out.n_cases or 1
        return out

    def _keyword(self, out, kind, value, line):
        if kind == "INPUT_FILE":
            out.input_file = ds.Ref(value, line)
        elif kind == "SYSTEM":
            out.system = ds.Ref(" ".join(value.split()), line)
        elif kind == "CLOSURE":
            v = value.replace(" ", "")
            if v not in ("+1", "1", "-1"):
                raise self.err(f"Loop Closure: expected +1 or -1, found '{value}'", line)
            out.closure = -1 if v == "-1" else 1
        elif kind == "CASES":
            out.n_cases = integer(value, "Number of Cases", line)
            if out.n_cases < 1:
                raise self.err(f"Number of Cases: expected 1 or more, found {out.n_cases}", line)
            if out.n_cases > MAX_CASES:
                raise self.err(f"Number of Cases: {out.n_cases} is beyond the limit of {MAX_CASES} "
                               "cases of one run (docs/dispersions.md)", line)
        elif kind == "SEED":
            out.seed = integer(value, "Base Seed", line)
            if out.seed < 0:
                raise self.err(f"Base Seed: expected a whole number >= 0, found {out.seed}", line)
        elif kind == "REQUIREMENTS":
            out.requirements = ds.Ref(value, line)
        elif kind == "TARGET":
            p, c = numbers(value, "Target Probability, Confidence", line,
                           names=("probability", "confidence"))
            if not (0 < p < 1 and 0 < c < 1):
                raise self.err("Target Probability, Confidence: both must lie strictly between 0 and "
                               f"1, found {p:g} {c:g}", line)
            out.target = (p, c)
        elif kind == "FREQUENCIES":
            out.n_frequencies = integer(value, "Frequency Points", line)
            if not 100 <= out.n_frequencies <= MAX_FREQUENCIES:
                raise self.err(f"Frequency Points: expected 100 to {MAX_FREQUENCIES}, found "
                               f"{out.n_frequencies}", line)
