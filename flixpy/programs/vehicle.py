"""Flight-vehicle modeling program: FLIGHT VEHICLE INPUT DATA -> state-space System.

The equations, sign conventions, units and the state/input/output order are
written once in ``docs/equations.md``; section numbers (§) below refer to it.

The model is assembled in implicit form.  Every equation is a row of
coefficients over ``[x, x_dot, u]`` that must sum to zero; stacking one row per
state gives ``E x_dot = A0 x + B0 u`` and the program returns
``A = E^-1 A0``, ``B = E^-1 B0`` (§13).  Outputs are rows over the same
columns, so an output may depend on state derivatives (accelerometers, load
torques, V-dot); they are substituted the same way.

``_build`` reads as the table of contents: the trim (§2-§5) and the signal
layout (§1), then one method of ``_Assembly`` per effect -- aerodynamics,
engines and TWD, disturbance, slosh loads, rigid-body equations, slosh and
flex equations, accelerometer states -- and the outputs by sensor kind.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field

import numpy as np

from ..datasets import FlightVehicle, ModalData
from ..errors import FlixpyError
from ..limits import MAX_MAGNITUDE, check_size
from ..model import System
from ..physics import aero as paero
from ..physics import flex as pflex
from ..physics import gust as pgust
from ..physics import rigid as prigid
from ..physics import sensors as psens
from ..physics import slosh as pslosh
from ..physics import tvc as ptvc
from ..physics import twd as ptwd
from ..physics.units import DEG2RAD

__all__ = ["run", "build_vehicle", "DEFAULT_OPTIONS", "RIGID_STATE_LABELS", "RIGID_OUTPUT_LABELS"]

#: Options of :func:`build_vehicle` and their defaults (docs/equations.md §14).
DEFAULT_OPTIONS = {
    "gravity": "euler",               # §5: "euler" or "rotation"
    "rate_derivatives": "per_deg_s",  # §6.2: "per_deg_s" or "normalized"
    "products_of_inertia": "negative",  # §3.1: "negative" or "positive"
    "speed_state": False,             # §4.4: add the airspeed perturbation dV as a state
    "altitude_state": False,          # §4.5: add the altitude perturbation dh as a state
    "slosh_accel": "axial",           # §9.1: "axial" (Ax) or "magnitude" (|A|)
    "slosh_axial_moment": True,       # §9.2: moment of the displaced slosh mass
    "thrust_follower": True,          # §11.3: thrust follows the local flex rotation
    "twd_pendulum": True,             # §8.1/§8.2: nozzle pendulum terms in A_x
    "vane_gust": True,                # §12.3: vanes see the gust flow angles
}

RIGID_STATE_LABELS = [
    "Roll Attitude (phi) (rad)", "Roll Rate (p-body) (rad/sec)",
    "Pitch Attitude (theta) (rad)", "Pitch Rate (q-body) (rad/sec)",
    "Yaw Attitude (psi) (rad)", "Yaw Rate (r-body) (rad/sec)",
    "Angle of Attack (alpha) (rad)", "Angle of Sideslip (beta) (rad)",
]

RIGID_OUTPUT_LABELS = [
    "Roll Attitude (phi) (radians)", "Roll Rate (p-body) (rad/sec)",
    "Pitch Attitude (thet) (radians)", "Pitch Rate (q-body) (rad/sec)",
    "Yaw Attitude (psi) (radians)", "Yaw Rate (r-body) (rad/sec)",
    "Angle of attack, alfa, (radian)", "Angle of sideslip, beta, (radian)",
    "Change in Altitude, delta-h, (feet)", "Forward Acceleration (V-dot) (ft/sec)",
    "Cross Range Velocity (Vcr) (ft/sec)",
]

_PHI, _P, _THETA, _Q, _PSI, _R, _ALPHA, _BETA = range(8)


def _engine_inputs(k: int, engine) -> tuple[bool, bool, bool]:
    """(pitch deflection, yaw deflection, throttle) of engine ``k`` (0-based) (§7.3)."""
    try:
        return ptvc.engine_inputs(engine.type, engine.max_pitch_deg, engine.max_yaw_deg)
    except ValueError as exc:
        raise FlixpyError(f"engine {k + 1} '{engine.name}': {exc}", line=engine.line or None) from None


def _node_key(label: str) -> str:
    return re.sub(r"\s+", " ", label.replace(":", " ")).strip().lower()


class _Rows:
    """Linear expressions over the columns [x (n), x_dot (n), u (m)]."""

    def __init__(self, n: int, m: int):
        self.n, self.m = n, m
        self.N = 2 * n + m

    def zero(self, k: int | None = None) -> np.ndarray:
        return np.zeros(self.N) if k is None else np.zeros((k, self.N))

    def x(self, i: int) -> np.ndarray:
        r = self.zero(); r[i] = 1.0; return r

    def xd(self, i: int) -> np.ndarray:
        r = self.zero(); r[self.n + i] = 1.0; return r

    def u(self, j: int) -> np.ndarray:
        r = self.zero(); r[2 * self.n + j] = 1.0; return r

    def xs(self, idx) -> np.ndarray:
        return np.array([self.x(i) for i in idx])

    def xds(self, idx) -> np.ndarray:
        return np.array([self.xd(i) for i in idx])


def _option(options: dict, where: dict) -> dict:
    unknown = sorted(set(options) - set(DEFAULT_OPTIONS))
    if unknown:
        raise FlixpyError(f"unknown vehicle option(s) {', '.join(unknown)}; known options: "
                          f"{', '.join(DEFAULT_OPTIONS)}").located(**where)
    opts = dict(DEFAULT_OPTIONS)
    opts.update(options)
    choices = {"gravity": ("euler", "rotation"), "rate_derivatives": ("per_deg_s", "normalized"),
               "products_of_inertia": ("negative", "positive"),
               "slosh_accel": ("axial", "magnitude")}
    for k, allowed in choices.items():
        if opts[k] not in allowed:
            raise FlixpyError(f"option {k}={opts[k]!r}: expected one of "
                              f"{', '.join(map(repr, allowed))}").located(**where)
    return opts


def build_vehicle(vehicle: FlightVehicle, modal: ModalData | None = None, **options) -> System:
    """Build the linear flight-vehicle model (docs/equations.md §1-§14).

    Parameters
    ----------
    vehicle : FlightVehicle
        The vehicle dataset (units: slug, ft, s, lb; angles in deg).
    modal : ModalData, optional
        The modal dataset named by ``vehicle.modal_title``; required when
        ``vehicle.n_bending > 0``.  Its first ``n_bending`` modes are used.
    **options
        See :data:`DEFAULT_OPTIONS` and docs/equations.md §14.

    Returns
    -------
    System
        Titled ``vehicle.title``, with labelled inputs, states and outputs in
        the order of docs/equations.md §1.

    Raises
    ------
    FlixpyError
        For inconsistent data (non-positive mass or inertia, non-positive
        velocity, missing or incomplete modal data, singular equations),
        located at the vehicle dataset.
    """
    where = vehicle.where
    try:
        _check_magnitudes(vehicle, vehicle.value_lines, "")
        if modal is not None and vehicle.n_bending:
            _check_magnitudes(modal, {}, f"modal data '{modal.title}': ")
        # products of extreme (but admitted) values may overflow; the rows that
        # did are refused by _check_finite, so numpy need not warn about them
        with np.errstate(over="ignore", invalid="ignore"):
            return _build(vehicle, modal, _option(options, where))
    except FlixpyError as exc:
        raise exc.located(**where)


def _check_magnitudes(obj, lines: dict, prefix: str, line: int | None = None) -> None:
    """Every number of a dataset (and of its engines, sensors, slosh modes,
    aero groups, flex modes) finite and of magnitude at most
    :data:`flixpy.limits.MAX_MAGNITUDE`.  The parser refuses the same when it
    reads a file; this holds it for datasets made or changed in Python (a
    sweep, a dispersion), at the line of the value where it is known."""
    skip = {"title", "file", "line", "comments", "end_line", "value_lines"}
    for f in dataclasses.fields(obj):
        if f.name in skip:
            continue
        value = getattr(obj, f.name)
        at = lines.get(f.name) or line
        if isinstance(value, (list, tuple)) and value and dataclasses.is_dataclass(value[0]):
            for k, item in enumerate(value):
                _check_magnitudes(item, {}, f"{prefix}{f.name}[{k}].", getattr(item, "line", None) or at)
        elif dataclasses.is_dataclass(value):
            _check_magnitudes(value, lines, f"{prefix}{f.name}.", getattr(value, "line", None) or at)
        elif isinstance(value, dict):
            for key, x in value.items():
                _check_number(x, f"{prefix}{f.name}[{key!r}]",
                              lines.get(f"{prefix}{f.name}") or at)
        elif not isinstance(value, (str, bool)) and value is not None:
            _check_number(value, f"{prefix}{f.name}", at)


def _check_number(value, name: str, line: int | None) -> None:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return
    if arr.size == 0:
        return
    worst = arr.flat[int(np.argmax(np.where(np.isfinite(arr), np.abs(arr), np.inf)))]
    if not np.isfinite(worst) or abs(worst) > MAX_MAGNITUDE:
        raise FlixpyError(f"{name} = {worst:g} is beyond ±{MAX_MAGNITUDE:.0e}, the largest magnitude "
                          "an input value may have (docs/input_format.md, 'Limits')", line=line)


# ----------------------------------------------------------------------------- build
def _build(v: FlightVehicle, modal: ModalData | None, opt: dict) -> System:
    """The model, one step per section of docs/equations.md.  The loads come
    first: their sum is the reference specific force the equations use."""
    a = _Assembly(v, _flex_modes(v, modal), modal, opt)
    a.add_aero()                 # §6, with the gust flow of §10.1-§10.2
    a.add_engines()              # §7, §8, §11.3
    a.add_disturbance()          # §10.3
    a.add_slosh_loads()          # §9.2
    a.rigid_body_equations()     # §3.2, §4, §5
    a.slosh_equations()          # §9.1
    a.flex_equations()           # §11.2
    a.accelerometer_states()     # §12.2
    A, B = a.solve()             # §13
    C, D, outputs = a.outputs(A, B)
    return System(title=v.title, A=A, B=B, C=C, D=D, inputs=a.lay.inputs, states=a.lay.states,
                  outputs=outputs, source=_source(v), comments=list(v.comments))


@dataclass
class _Trim:
    """Trim quantities in model units (rad, rad/s; §2-§5)."""

    m: float
    V0: float
    g: float
    J: np.ndarray
    cg: np.ndarray
    alpha0: float
    beta0: float
    phi0: float
    theta0: float
    w0: np.ndarray           # trim body rates
    A0: np.ndarray           # trim sensed acceleration (specific force)
    vdot0: float
    qbar: float
    euler: bool              # attitude states are Euler angles (§3.2)
    e0: np.ndarray           # velocity direction and its partials (§4.1)
    ea: np.ndarray
    eb: np.ndarray

    @property
    def v0(self) -> np.ndarray:
        return self.V0 * self.e0

    @property
    def cb2(self) -> float:
        return float(np.cos(self.beta0) ** 2)


def _trim(v: FlightVehicle, opt: dict) -> _Trim:
    m = float(v.mass_slug)
    if not m > 0:
        raise FlixpyError(f"vehicle mass must be positive, got {v.mass_slug}",
                          line=_line(v, "mass_slug"))
    V0 = float(v.velocity_ftps)
    if not V0 > 0:
        raise FlixpyError(f"trim velocity must be positive (alpha, beta and aero terms divide "
                          f"by V0), got {v.velocity_ftps} ft/s", line=_line(v, "velocity_ftps"))
    J = _inertia(v, opt["products_of_inertia"])
    alpha0, beta0 = v.alpha_deg * DEG2RAD, v.beta_deg * DEG2RAD
    phi0, theta0, _psi0 = np.asarray(v.euler_deg, float) * DEG2RAD
    e0, ea, eb = prigid.wind_axes(alpha0, beta0)
    return _Trim(m=m, V0=V0, g=float(v.gravity_ftps2), J=J, cg=np.asarray(v.cg_ft, float),
                 alpha0=alpha0, beta0=beta0, phi0=phi0, theta0=theta0,
                 w0=np.asarray(v.rates_dps, float) * DEG2RAD, A0=np.asarray(v.accel_ftps2, float),
                 vdot0=float(v.vdot_ftps2), qbar=float(v.qbar_psf),
                 euler=str(v.attitude).strip().lower().startswith("euler"), e0=e0, ea=ea, eb=eb)


def _flex_modes(v: FlightVehicle, modal: ModalData | None) -> list:
    """The first ``n_bending`` modes of the modal data, checked (§11.1)."""
    nb = int(v.n_bending or 0)
    if nb <= 0:
        return []
    if modal is None:
        t = v.modal_title.text if v.modal_title is not None else "(no title)"
        raise FlixpyError(f"the vehicle has {nb} bending modes but no modal data "
                          f"'{t}' was given", line=_line(v, "n_bending"))
    if v.modal_title is not None and _node_key(str(v.modal_title)) != _node_key(modal.title):
        raise FlixpyError(f"modal data title '{modal.title}' does not match the vehicle's "
                          f"'{v.modal_title}'", line=v.modal_title.line or None)
    if len(modal.modes) < nb:
        raise FlixpyError(f"the vehicle asks for {nb} bending modes but modal data "
                          f"'{modal.title}' has {len(modal.modes)}", line=_line(v, "n_bending"))
    return list(modal.modes[:nb])


@dataclass
class _Layout:
    """The state and input order of docs/equations.md §1.1-§1.2."""

    states: list = field(default_factory=list)
    inputs: list = field(default_factory=list)
    iV: int | None = None             # speed state (option)
    ih: int | None = None             # altitude state (option)
    slosh: list = field(default_factory=list)     # first state of each slosh mode
    flex: list = field(default_factory=list)      # first state of each flex mode
    acc: list = field(default_factory=list)       # (velocity, position) state per accelerometer
    twd: bool = False
    dy: dict = field(default_factory=dict)        # engine -> pitch deflection input
    dz: dict = field(default_factory=dict)        # engine -> yaw deflection input
    ddy: dict = field(default_factory=dict)       # engine -> pitch gimbal acceleration (TWD)
    ddz: dict = field(default_factory=dict)
    thr: dict = field(default_factory=dict)       # engine -> thrust variation
    dist: int | None = None                       # the disturbance input
    dist_kind: str = "none"


def _layout(v: FlightVehicle, modes: list, opt: dict, euler: bool) -> _Layout:
    lay = _Layout()
    _add_states(lay, v, modes, opt, euler)
    _add_inputs(lay, v, *_engine_kinds(v))
    return lay


def _add_states(lay: _Layout, v: FlightVehicle, modes: list, opt: dict, euler: bool) -> None:
    """The states in the order of §1.1."""
    x = lay.states = list(RIGID_STATE_LABELS)
    if euler:
        x[0] = "Roll Euler Angle (phi) (rad)"
        x[2] = "Pitch Euler Angle (theta) (rad)"
        x[4] = "Yaw Euler Angle (psi) (rad)"
    if opt["speed_state"]:
        lay.iV = len(x); x.append("Velocity Perturbation (dV) (ft/sec)")
    if opt["altitude_state"]:
        lay.ih = len(x); x.append("Altitude Perturbation (dh) (feet)")
    for s in v.slosh:
        lay.slosh.append(len(x))
        x += [f"{s.name} Slosh Displacement y (ft)", f"{s.name} Slosh Velocity y (ft/sec)",
              f"{s.name} Slosh Displacement z (ft)", f"{s.name} Slosh Velocity z (ft/sec)"]
    for k, _mode in enumerate(modes):
        lay.flex.append(len(x))
        x += [f"Flex Mode {k + 1} Displacement (eta-{k + 1})", f"Flex Mode {k + 1} Rate (eta_dot-{k + 1})"]
    for k, a in enumerate(v.accelerometers):
        kind = _acc_kind(a.kind)
        if kind == "velocity":
            lay.acc.append((len(x), None))
            x.append(f"Accelerom # {k + 1} Velocity State (ft/sec)")
        elif kind == "position":
            lay.acc.append((len(x) + 1, len(x)))
            x += [f"Accelerom # {k + 1} Position State (ft)", f"Accelerom # {k + 1} Velocity State (ft/sec)"]
        else:
            lay.acc.append((None, None))


def _engine_kinds(v: FlightVehicle):
    """The engines with pitch, yaw and throttle inputs (§7.3), and whether TWD is on (§8)."""
    pitch_eng, yaw_eng, thr_eng = [], [], []
    for k, eng in enumerate(v.engines):
        hp, hy, ht = _engine_inputs(k, eng)
        if hp:
            pitch_eng.append(k)
        if hy:
            yaw_eng.append(k)
        if ht:
            thr_eng.append(k)
        if eng.thrust_nominal_lb < 0:
            raise FlixpyError(f"engine {k + 1} '{eng.name}': negative thrust {eng.thrust_nominal_lb}",
                              line=eng.line or None)
    twd = bool(v.twd) and bool(pitch_eng or yaw_eng)
    if twd:
        for k, eng in enumerate(v.engines):
            if (k in pitch_eng or k in yaw_eng) and (eng.inertia_slugft2 < 0 or eng.mass_slug < 0):
                raise FlixpyError(f"engine {k + 1} '{eng.name}': negative engine mass or inertia",
                                  line=eng.line or None)
    return pitch_eng, yaw_eng, thr_eng, twd


def _add_inputs(lay: _Layout, v: FlightVehicle, pitch_eng, yaw_eng, thr_eng, twd) -> None:
    """The inputs in the order of §1.2."""
    dist = v.disturbance
    lay.dist_kind = (dist.kind or "none").lower() if dist is not None else "none"
    if lay.dist_kind not in ("none", "gust", "force", "torque"):
        raise FlixpyError(f"unknown disturbance kind '{dist.kind}'; expected Gust, Force or Torque")
    lay.twd = twd
    u = lay.inputs
    for k in pitch_eng:
        lay.dy[k] = len(u); u.append(f"Engine #{k + 1} Pitch Deflection dy-{k + 1} (rad)")
    for k in yaw_eng:
        lay.dz[k] = len(u); u.append(f"Engine #{k + 1} Yaw Deflection dz-{k + 1} (rad)")
    if twd:
        for k in pitch_eng:
            lay.ddy[k] = len(u)
            u.append(f"Engine #{k + 1} Pitch Gimbal Acceleration ddy-{k + 1} (rad/sec^2)")
        for k in yaw_eng:
            lay.ddz[k] = len(u)
            u.append(f"Engine #{k + 1} Yaw Gimbal Acceleration ddz-{k + 1} (rad/sec^2)")
    for k in thr_eng:
        lay.thr[k] = len(u); u.append(f"Engine #{k + 1} Thrust Variation dT-{k + 1} (lb)")
    if lay.dist_kind != "none":
        lay.dist = len(u)
        u.append({"gust": "Wind-Gust Velocity (ft/sec)", "force": "Disturbance Force (lb)",
                  "torque": "Disturbance Torque (ft-lb)"}[lay.dist_kind])


class _Assembly:
    """The rows of one vehicle model over the columns [x, x_dot, u] (§13):
    one equation per state, and the external force and moment on the rigid
    body that the loads add up to (§4.3)."""

    def __init__(self, v: FlightVehicle, modes: list, modal: ModalData | None, opt: dict):
        self.v, self.modes, self.modal, self.opt = v, modes, modal, opt
        self.t = t = _trim(v, opt)
        self.lay = lay = _layout(v, modes, opt, t.euler)
        check_size(len(lay.states), "number of states")
        check_size(len(lay.inputs), "number of inputs")
        self.R = R = _Rows(len(lay.states), len(lay.inputs))
        self.eqs: list[np.ndarray | None] = [None] * R.n
        self.F_ext = R.zero(3)
        self.M_ext = R.zero(3)
        self.point_loads = []    # (node label, force (3,N), torque (3,N)): flex generalized forces
        self.engine_data = []
        self.slosh_data = []

        # flex coordinates and the mode shapes by location (§11)
        self.shapes = [{_node_key(name): sh for name, sh in reversed(mode.shapes.items())}
                       for mode in modes]
        self.eta = np.array([R.x(i) for i in lay.flex]).reshape(-1, R.N)
        self.eta_d = np.array([R.x(i + 1) for i in lay.flex]).reshape(-1, R.N)
        self.eta_dd = np.array([R.xd(i + 1) for i in lay.flex]).reshape(-1, R.N)

        # rigid-body kinematic quantities (§3, §4)
        self.omega = R.xs([_P, _Q, _R])
        self.omega_dot = R.xds([_P, _Q, _R])
        self.att = R.xs([_PHI, _THETA, _PSI])
        self.Theta = prigid.euler_to_body_rotation(t.phi0, t.theta0) @ self.att if t.euler else self.att
        self.alpha, self.beta = R.x(_ALPHA), R.x(_BETA)
        self.dV = R.x(lay.iV) if lay.iV is not None else R.zero()
        self.dh = R.x(lay.ih) if lay.ih is not None else R.zero()
        self.dv = (np.outer(t.e0, self.dV) + t.V0 * np.outer(t.ea, self.alpha)
                   + t.V0 * np.outer(t.eb, self.beta))

        # air-relative flow with the gust (§10.1-§10.2, §6.1)
        dv_air = self.dv.copy()
        if lay.dist_kind == "gust":
            d_g = pgust.gust_direction(v.disturbance.azimuth_deg * DEG2RAD,
                                       v.disturbance.elevation_deg * DEG2RAD)
            dv_air = dv_air + np.outer(d_g, R.u(lay.dist))
        self.alpha_air = t.ea @ dv_air / (t.V0 * t.cb2)
        self.beta_air = t.eb @ dv_air / t.V0
        self.V_air = t.e0 @ dv_air

    # -- flex motion at a node (§11.1) ------------------------------------------
    def shapes_at(self, label: str):
        """(phi, sigma) arrays of shape (n_modes, 3) at a modal-data location."""
        key = _node_key(label)
        phis, sigs = [], []
        for mode, shapes in zip(self.modes, self.shapes):
            found = shapes.get(key)
            if found is None:
                raise FlixpyError(f"modal data '{self.modal.title}', mode {mode.number}: no mode "
                                  f"shape at location '{label}', which the vehicle needs")
            ph, sg = pflex.mode_shape(found)
            phis.append(ph); sigs.append(sg)
        return np.array(phis).reshape(-1, 3), np.array(sigs).reshape(-1, 3)

    def local(self, label: str):
        """Flex displacement, rotation, velocity, rotation rate, acceleration and
        rotational acceleration at a node, then its (phi, sigma)."""
        if not self.modes:
            z = self.R.zero(3)
            return z, z, z, z, z, z, None, None
        ph, sg = self.shapes_at(label)
        return (ph.T @ self.eta, sg.T @ self.eta, ph.T @ self.eta_d, sg.T @ self.eta_d,
                ph.T @ self.eta_dd, sg.T @ self.eta_dd, ph, sg)

    # -- loads -------------------------------------------------------------------
    def add_aero(self) -> None:
        """Aerodynamic force and moment (§6)."""
        v, t, R = self.v, self.t, self.R
        aero_vars = np.array([self.alpha_air, self.beta_air, R.x(_P), R.x(_Q), R.x(_R), R.xd(_ALPHA),
                              R.xd(_BETA), self.V_air, self.dh,
                              (2.0 * t.qbar / t.V0) * self.V_air
                              + 0.5 * t.V0 ** 2 * float(v.drho_dh) * self.dh])
        P = paero.force_moment_partials(v.aero, t.qbar, v.sref_ft2, v.cbar_ft, v.span_ft, t.V0,
                                        np.asarray(v.mrc_ft, float) - t.cg, self.opt["rate_derivatives"])
        FM = P @ aero_vars
        self.F_ext = self.F_ext + FM[:3]
        self.M_ext = self.M_ext + FM[3:]

    def add_engines(self) -> None:
        """TVC forces (§7.2), tail-wags-dog reactions (§8.1) and the thrust follower (§11.3)."""
        t, R, lay, opt = self.t, self.R, self.lay, self.opt
        for k, eng in enumerate(self.v.engines):
            Dy, Dz = eng.mount_pitch_deg * DEG2RAD, eng.mount_yaw_deg * DEG2RAD
            T = float(eng.thrust_nominal_lb)
            u0 = ptvc.thrust_direction(Dy, Dz)
            du_dy, du_dz = ptvc.deflection_partials(Dy, Dz)
            hy, hz = ptvc.hinge_axes(Dy)
            rho = np.asarray(eng.gimbal_ft, float) - t.cg
            label = f"TVC Engine No: {k + 1}"
            fl = self.local(label)
            F = R.zero(3)
            Tq = R.zero(3)
            if k in lay.dy:
                F = F + T * np.outer(du_dy, R.u(lay.dy[k]))
            if k in lay.dz:
                F = F + T * np.outer(du_dz, R.u(lay.dz[k]))
            if k in lay.thr:
                F = F + np.outer(u0, R.u(lay.thr[k]))
            if self.modes and opt["thrust_follower"]:
                # thrust turns with the local structure: dF = T eps x u0 (§11.3)
                F = F + T * (-prigid.skew(u0)) @ fl[1]
                # and is applied at the displaced gimbal: dM = dr x T u0
                Tq = Tq + T * (-prigid.skew(u0)) @ fl[0]
            if lay.twd:
                for h, idd, idl in ((hy, lay.ddy, lay.dy), (hz, lay.ddz, lay.dz)):
                    if k not in idd:
                        continue
                    Ft, _Mt = ptwd.reaction_per_accel(eng.mass_slug, eng.inertia_slugft2, eng.arm_ft,
                                                      h, u0, rho)
                    F = F + np.outer(Ft, R.u(idd[k]))
                    Tq = Tq + np.outer(-eng.inertia_slugft2 * h, R.u(idd[k]))
                    if opt["twd_pendulum"]:
                        Mp = ptwd.pendulum_moment_per_deflection(eng.mass_slug, eng.arm_ft, h, u0, t.A0)
                        Tq = Tq + np.outer(Mp, R.u(idl[k]))
            self.F_ext = self.F_ext + F
            self.M_ext = self.M_ext + prigid.skew(rho) @ F + Tq
            self.point_loads.append((label, F, Tq))
            self.engine_data.append((k, eng, u0, hy, hz, rho, fl))

    def add_disturbance(self) -> None:
        """A force or torque disturbance input (§10.3)."""
        kind, dist = self.lay.dist_kind, self.v.disturbance
        if kind not in ("force", "torque"):
            return
        dvec = np.asarray(dist.direction, float)
        nrm = np.linalg.norm(dvec)
        if nrm == 0:
            raise FlixpyError(f"the disturbance {kind} direction is zero", line=dist.line or None)
        dvec = dvec / nrm
        if kind == "force":
            Fd = np.outer(dvec, self.R.u(self.lay.dist))
            self.F_ext = self.F_ext + Fd
            self.M_ext = self.M_ext + prigid.skew(np.asarray(dist.location_ft, float) - self.t.cg) @ Fd
        else:
            self.M_ext = self.M_ext + np.outer(dvec, self.R.u(self.lay.dist))

    def add_slosh_loads(self) -> None:
        """The slosh masses' inertial loads on the vehicle (§9.2)."""
        t, R = self.t, self.R
        for s, base in zip(self.v.slosh, self.lay.slosh):
            if s.mass_slug < 0:
                raise FlixpyError(f"slosh mode '{s.name}': negative mass {s.mass_slug}", line=s.line or None)
            if s.mass_slug >= t.m:
                raise FlixpyError(f"slosh mode '{s.name}': mass {s.mass_slug} is not smaller than "
                                  f"the vehicle mass {t.m}", line=s.line or None)
            d = np.array([R.zero(), R.x(base), R.x(base + 2)])
            dd = np.array([R.zero(), R.xd(base + 1), R.xd(base + 3)])
            rho = np.asarray(s.location_ft, float) - t.cg
            fl = self.local(f"Slosh {s.name}")
            rel = dd + fl[4]             # slosh-mass acceleration relative to the rigid frame
            self.F_ext = self.F_ext - s.mass_slug * rel
            Tq = R.zero(3)
            if self.opt["slosh_axial_moment"]:
                Tq = pslosh.axial_load_moment(s.mass_slug, t.A0) @ d[1:]
            self.M_ext = self.M_ext - s.mass_slug * prigid.skew(rho) @ rel + Tq
            self.slosh_data.append((s, base, rho, fl, dd, Tq))

    # -- equations -----------------------------------------------------------------
    def point_accel(self, rho, fl) -> np.ndarray:
        """Specific force at a body point (§4.3); needs the loads summed."""
        w0 = self.t.w0
        rho = np.asarray(rho, float)
        cen = -prigid.skew(w0) @ prigid.skew(rho) - prigid.skew(np.cross(w0, rho))
        return self.f_ref - prigid.skew(rho) @ self.omega_dot + cen @ self.omega + fl[4]

    def rigid_body_equations(self) -> None:
        """Kinematics (§3.2), rotation (§4.2), translation in wind variables (§4.1),
        with gravity (§5), and the optional speed and altitude states (§4.4, §4.5)."""
        v, t, R, lay, eqs = self.v, self.t, self.R, self.lay, self.eqs
        self.f_ref = self.F_ext / t.m

        G = prigid.gravity_partials(t.g, t.phi0, t.theta0, self.opt["gravity"])
        self.dg = G @ self.att
        self.down = prigid.down_direction(t.phi0, t.theta0)
        if lay.ih is not None and v.earth_radius_ft > 0:
            self.dg = self.dg - (2.0 * t.g / float(v.earth_radius_ft)) * np.outer(self.down, self.dh)

        if t.euler:
            try:
                Ka, Kw = prigid.euler_kinematics(t.phi0, t.theta0, t.w0)
            except ValueError as exc:
                raise FlixpyError(f"{exc} (Attitude=Euler Angles; the pitch attitude Thet_o is "
                                  f"{v.euler_deg[1]:g} deg)", line=_line(v, "euler_deg")) from None
            kin = R.xds([_PHI, _THETA, _PSI]) - Ka @ self.att - Kw @ self.omega
        else:
            kin = R.xds([_PHI, _THETA, _PSI]) - self.omega
        eqs[_PHI], eqs[_THETA], eqs[_PSI] = kin

        J, w0, omega = t.J, t.w0, self.omega
        rot = J @ self.omega_dot + prigid.skew(w0) @ J @ omega - prigid.skew(J @ w0) @ omega - self.M_ext
        eqs[_P], eqs[_Q], eqs[_R] = rot

        acc_kin = (t.V0 * (np.outer(t.ea, R.xd(_ALPHA)) + np.outer(t.eb, R.xd(_BETA)))
                   + t.vdot0 * (np.outer(t.ea, self.alpha) + np.outer(t.eb, self.beta))
                   - prigid.skew(t.v0) @ omega + prigid.skew(w0) @ self.dv)
        if lay.iV is not None:
            acc_kin = acc_kin + np.outer(t.e0, R.xd(lay.iV))
        res = acc_kin - self.f_ref - self.dg
        eqs[_ALPHA] = t.ea @ res / (t.V0 * t.cb2)
        eqs[_BETA] = t.eb @ res / t.V0
        if lay.iV is not None:
            eqs[lay.iV] = t.e0 @ res
        if lay.ih is not None:
            hdot = -self.down @ (self.dv - prigid.skew(t.v0) @ self.Theta)
            eqs[lay.ih] = R.xd(lay.ih) - hdot

    def slosh_equations(self) -> None:
        """The spring-mass equations, frequencies scaled to the acceleration (§9.1)."""
        t, R, eqs = self.t, self.R, self.eqs
        A0 = t.A0
        a_ref = abs(A0[0]) if self.opt["slosh_accel"] == "axial" else float(np.linalg.norm(A0))
        if self.slosh_data and not t.g > 0:
            raise FlixpyError(f"gravity g must be positive to scale the slosh frequencies (given at "
                              f"1 g), got {t.g}", line=_line(self.v, "gravity_ftps2"))
        for s, base, rho, fl, _dd, _tq in self.slosh_data:
            wy = pslosh.scaled_frequency(s.freq_y_1g_rps, a_ref, t.g)
            wz = pslosh.scaled_frequency(s.freq_z_1g_rps, a_ref, t.g)
            a_p = self.point_accel(rho, fl)
            eqs[base] = R.xd(base) - R.x(base + 1)
            eqs[base + 1] = (R.xd(base + 1) + 2 * s.damping_y * wy * R.x(base + 1) + wy ** 2 * R.x(base)
                             + a_p[1])
            eqs[base + 2] = R.xd(base + 2) - R.x(base + 3)
            eqs[base + 3] = (R.xd(base + 3) + 2 * s.damping_z * wz * R.x(base + 3) + wz ** 2 * R.x(base + 2)
                             + a_p[2])

    def flex_equations(self) -> None:
        """The mode equations with the generalized forces of the point loads (§11.2)."""
        if not self.modes:
            return
        R, eqs = self.R, self.eqs
        Q = R.zero(len(self.modes))
        for label, Fp, Tp in self.point_loads:
            ph, sg = self.shapes_at(label)
            Q = Q + pflex.generalized_force_row(ph, sg, Fp, Tp)
        for s, _base, rho, fl, dd, Tq in self.slosh_data:
            # the slosh mass is not part of the modal mass; it loads the structure
            # at its tank node with -m_s (specific acceleration of the mass) (§11.2)
            Fp = -s.mass_slug * (self.point_accel(rho, fl) + dd)
            Q = Q + pflex.generalized_force_row(fl[6], fl[7], Fp, Tq)
        for k, (mode, base) in enumerate(zip(self.modes, self.lay.flex)):
            if not mode.gen_mass_slug > 0:
                raise FlixpyError(f"modal data '{self.modal.title}', mode {mode.number}: generalized "
                                  f"mass must be positive, got {mode.gen_mass_slug}")
            w, z = float(mode.freq_rps), float(mode.damping)
            eqs[base] = R.xd(base) - R.x(base + 1)
            eqs[base + 1] = (R.xd(base + 1) + 2 * z * w * R.x(base + 1) + w ** 2 * R.x(base)
                             - Q[k] / mode.gen_mass_slug)

    def accelerometer_states(self) -> None:
        """What every accelerometer measures, and the integrator states of the
        velocity and position kinds (§12.2)."""
        R, eqs = self.R, self.eqs
        self.acc_meas = []
        for k, a in enumerate(self.v.accelerometers):
            e = _sensor_axis(f"accelerometer {k + 1}", a.axis, "X, Y or Z")
            fl = self.local(f"Acceleromet No {k + 1}")
            self.acc_meas.append(e @ self.point_accel(np.asarray(a.location_ft, float) - self.t.cg, fl))
            iv_, ip_ = self.lay.acc[k]
            if iv_ is not None:
                eqs[iv_] = R.xd(iv_) - self.acc_meas[-1]
            if ip_ is not None:
                eqs[ip_] = R.xd(ip_) - R.x(iv_)

    def solve(self):
        """``E x_dot = A x + B u`` solved for x_dot (§13)."""
        n = self.R.n
        Nmat = np.array(self.eqs)
        _check_finite(Nmat, self.lay.states, "the equation of")
        E = Nmat[:, n:2 * n]
        A_ = -Nmat[:, :n]
        B_ = -Nmat[:, 2 * n:]
        if not n:
            return A_, B_
        cond = np.linalg.cond(E)
        if not np.isfinite(cond) or cond > 1e12:
            raise FlixpyError("the vehicle equations are singular (the alpha-dot/beta-dot "
                              "derivatives or the slosh/flex inertial coupling make the "
                              "mass matrix singular)")
        return np.linalg.solve(E, A_), np.linalg.solve(E, B_)

    # -- outputs -----------------------------------------------------------------
    def outputs(self, A, B):
        """C, D and the labels of the outputs in the order of §1.3: the rigid
        ones (§4.4-§4.6), gyros, accelerometers, vanes (§12), load torques (§8.2)."""
        rows, labels = [], []
        for part in (self._rigid_outputs, self._gyro_outputs, self._accelerometer_outputs,
                     self._vane_outputs, self._load_torque_outputs):
            r, lab = part()
            rows += r
            labels += lab
        Y = np.array(rows)
        _check_finite(Y, labels, "the output")
        n = self.R.n
        Cx, Cd, Cu = Y[:, :n], Y[:, n:2 * n], Y[:, 2 * n:]
        return Cx + Cd @ A, Cu + Cd @ B, labels

    def _rigid_outputs(self):
        t, R = self.t, self.R
        rows = [R.x(i) for i in range(8)]
        rows.append(self.dh)                                                        # 9: delta-h (§4.5)
        rows.append(t.e0 @ (self.f_ref + self.dg) - t.e0 @ (prigid.skew(t.w0) @ self.dv))  # 10: V-dot (§4.4)
        nvec = np.cross(self.down, t.e0)
        if np.linalg.norm(nvec) < 1e-9:
            nvec = np.array([0.0, 1.0, 0.0])
        nvec = nvec / np.linalg.norm(nvec)
        rows.append(nvec @ (self.dv - prigid.skew(t.v0) @ self.Theta))                # 11: Vcr (§4.6)
        return rows, list(RIGID_OUTPUT_LABELS)

    def _gyro_outputs(self):
        rows, labels = [], []
        for k, gy in enumerate(self.v.gyros):
            e = _sensor_axis(f"gyro {k + 1}", gy.axis, "Roll, Pitch or Yaw")
            fl = self.local(f"Gyro No {k + 1}")
            axis = gy.axis.strip().capitalize()
            kind = str(gy.kind).strip().lower()
            if kind.startswith("att"):
                rows.append(e @ (self.att + fl[1]))
                labels.append(f"Attitude-Gyro # {k + 1}, {axis} Attitude (Body) (radians)")
            elif kind.startswith("rate"):
                rows.append(e @ (self.omega + fl[3]))
                labels.append(f"Rate-Gyro # {k + 1}, {axis} Rate (Body) (rad/sec)")
            else:
                raise FlixpyError(f"gyro {k + 1}: unknown kind '{gy.kind}'; expected Attitude or Rate",
                                  line=gy.line or None)
        return rows, labels

    def _accelerometer_outputs(self):
        R, rows, labels = self.R, [], []
        for k, a in enumerate(self.v.accelerometers):
            letter = "XYZ"[int(np.argmax(psens.axis_vector(a.axis)))]
            kind = _acc_kind(a.kind)
            iv_, ip_ = self.lay.acc[k]
            if kind == "acceleration":
                rows.append(self.acc_meas[k])
                labels.append(f"Accelerom # {k + 1}, (along {letter}), (ft/sec^2) Translat. Accelerat.")
            elif kind == "velocity":
                rows.append(R.x(iv_))
                labels.append(f"Accelerom # {k + 1}, (along {letter}), (ft/sec) Translat. Velocity")
            else:
                rows.append(R.x(ip_))
                labels.append(f"Accelerom # {k + 1}, (along {letter}), (feet) Translat. Position")
        return rows, labels

    def _vane_outputs(self):
        t, rows, labels = self.t, [], []
        a_base = self.alpha_air if self.opt["vane_gust"] else self.alpha
        b_base = self.beta_air if self.opt["vane_gust"] else self.beta
        for k, vane in enumerate(self.v.vanes):
            fl = self.local(f"Vane No {k + 1}")
            ka, kb, Wa, Wb, Ra, Rb = psens.vane_partials(t.V0, t.alpha0, t.beta0,
                                                         np.asarray(vane.location_ft, float) - t.cg)
            rows.append(a_base + Wa @ self.omega + ka @ fl[2] + Ra @ fl[1])
            rows.append(b_base + Wb @ self.omega + kb @ fl[2] + Rb @ fl[1])
            labels += [f"Alpha Sensed at Vane # {k + 1} (radian)", f"Beta Sensed at Vane # {k + 1} (radian)"]
        return rows, labels

    def _load_torque_outputs(self):
        rows, labels = [], []
        if not self.lay.twd:
            return rows, labels
        lay, A0 = self.lay, self.t.A0
        for axis, idd, idl in (("Pitch", lay.ddy, lay.dy), ("Yaw", lay.ddz, lay.dz)):
            for k, eng, u0, hy, hz, rho, fl in self.engine_data:
                if k not in idd:
                    continue
                h = hy if axis == "Pitch" else hz
                w_rot, w_acc, k_d = ptwd.load_torque_terms(eng.mass_slug, eng.inertia_slugft2,
                                                           eng.arm_ft, h, u0, A0)
                row = w_rot @ (self.omega_dot + fl[5]) + w_acc @ self.point_accel(rho, fl)
                if self.opt["twd_pendulum"]:
                    row = row + k_d * self.R.u(idl[k])
                rows.append(row)
                tag = "y" if axis == "Pitch" else "z"
                labels.append(f"Engine #{k + 1} {axis} Load-Torque TL{tag}-{k + 1} (ft-lb)")
        return rows, labels


def _check_finite(rows: np.ndarray, labels: list[str], what: str) -> None:
    """Refuse a row of coefficients that overflowed (before LAPACK sees it)."""
    bad = np.flatnonzero(~np.all(np.isfinite(rows), axis=1))
    if bad.size:
        raise FlixpyError(f"{what} '{labels[bad[0]]}' overflows: its coefficients are products of "
                          "the dataset's values beyond the range of a double (check the magnitudes "
                          "of the values; docs/input_format.md, 'Limits')")


def _inertia(v: FlightVehicle, products: str) -> np.ndarray:
    try:
        return prigid.vehicle_inertia(v.inertia_slugft2, products)
    except ValueError as exc:
        raise FlixpyError(str(exc), line=_line(v, "inertia_slugft2")) from None


def _line(v: FlightVehicle, name: str) -> int | None:
    """The line of the vehicle dataset that holds field ``name`` (None: unknown)."""
    return v.value_lines.get(name) or None


def _sensor_axis(sensor: str, axis: str, expected: str) -> np.ndarray:
    """The unit body axis a gyro or accelerometer measures along (§12)."""
    try:
        return psens.axis_vector(axis)
    except KeyError:
        raise FlixpyError(f"{sensor}: unknown axis '{axis}'; expected {expected}") from None


def _acc_kind(kind: str) -> str:
    k = str(kind).strip().lower()
    if k.startswith("pos"):
        return "position"
    if k.startswith("vel"):
        return "velocity"
    if k.startswith("acc") or k == "":
        return "acceleration"
    raise FlixpyError(f"unknown accelerometer kind '{kind}'; expected Position, Velocity or "
                      "Acceleration")


def _source(v: FlightVehicle) -> str:
    if v.file:
        return f"{v.file}: {v.KIND} '{v.title}'"
    return f"{v.KIND} '{v.title}'"


def run(d: FlightVehicle, ctx) -> System:
    """The program of a FLIGHT VEHICLE dataset (see :mod:`flixpy.programs`)."""
    modal = ctx.dataset(ModalData, d.modal_title) if d.modal_title else None
    return build_vehicle(d, modal)
