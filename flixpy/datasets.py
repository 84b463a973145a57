"""Typed datasets: what the parser builds from a Flixan ``.Inp`` file.

One class per dataset kind, and the class is the unit of the kind: next to
its fields it carries its syntax -- header line, grammar, batch keywords --
declared in its class statement (``class Interconnection(Dataset,
kind="interconnection", header="INTERCONNECTION OF SYSTEMS", ...)``, see
:class:`Dataset`).  A class with a header is registered in :data:`KINDS`,
from which the parser's header table and batch keywords are derived; its transformer
(:mod:`flixpy.transform`) and its program (:data:`flixpy.programs.PROGRAMS`)
are found by the class.  ``docs/adding_a_dataset_kind.md`` walks through it.

Every dataset knows the file and line it came
from (for error messages) and its title.  Fields are named with their unit;
angles are kept in the units of the input file (degrees), the programs
convert.  References to other datasets, systems and matrices are kept as
:class:`Ref` objects that carry their own line number, so that a program can
report ``FILE:LINE: kind 'title': no system named ...``.

Sign conventions and axes are written down once, in ``docs/equations.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

__all__ = [
    "KINDS", "Ref", "Dataset", "Batch", "BatchStep",
    "Engine", "Gyro", "Accelerometer", "Vane", "SloshMode", "Disturbance",
    "AeroCoefficients", "FlightVehicle", "FlexMode", "ModalData",
    "HydraulicActuatorB", "TFBlock", "Gain3", "TransferFunctions",
    "SystemModification", "Connection", "Section", "Interconnection",
    "LQRDesign", "MixingLogic", "MatlabConversion", "DispersedParameter", "Dispersion",
]


@dataclass
class Ref:
    """A reference to something by title or name, with where it was written."""

    text: str
    line: int

    def __str__(self) -> str:
        return self.text


#: Every dataset kind (a :class:`Dataset` subclass with a ``HEADER``), in
#: the order the classes are defined.
KINDS: list[type] = []


@dataclass
class Dataset:
    """Common part of every dataset.

    Class attributes (the kind's syntax and role, given as keywords of the
    class statement, see ``__init_subclass__``)
    ----------------------------------------------------------------------
    KIND : str
        The kind's name in messages, e.g. ``"interconnection"``.
    HEADER : str
        The header line's prefix, e.g. ``"INTERCONNECTION OF SYSTEMS"``.
        Giving it registers the class in :data:`KINDS`.
    GRAMMAR : str or Path
        The lark grammar of the body: a name in ``grammar/`` (without
        ``.lark``) or the path of a ``.lark`` file.
    BATCH_KEYWORDS : tuple of str
        The batch keywords that run this kind, as printed (matched without
        case; a keyword may be cut short to 9 characters or more).
    HEADER_VALUE : bool
        The header line carries a value after its dots (the actuator type).
    EXTRA_TITLES : tuple of str
        What the title lines after the title are (the old system's title of
        a system modification), for the message when one is missing.
    DEFINITIONS : bool
        The body may hold ``Definitions of Inputs/Outputs = N`` label blocks.
    EXPORTS : bool
        Running it makes no system or matrix: it writes a file after the run.
    NOT_RUNNABLE : str
        Why a dataset of this kind is not run by itself (it is referred to),
        or ``""`` when it is run by its program.

    Attributes
    ----------
    title : str
        Line 2 of the dataset; the key under which its result is stored.
    file : str
        Input file name as shown in messages.
    line : int
        Line number of the header line.
    comments : list of str
        The ``!`` lines right after the title (without the ``!``).
    end_line : int
        Line number of the last line of the dataset.
    """

    KIND: ClassVar[str] = "dataset"
    HEADER: ClassVar[str] = ""
    GRAMMAR: ClassVar[str] = ""
    BATCH_KEYWORDS: ClassVar[tuple[str, ...]] = ()
    HEADER_VALUE: ClassVar[bool] = False
    EXTRA_TITLES: ClassVar[tuple[str, ...]] = ()
    DEFINITIONS: ClassVar[bool] = False
    EXPORTS: ClassVar[bool] = False
    NOT_RUNNABLE: ClassVar[str] = ""
    title: str = ""
    file: str = ""
    line: int = 0
    comments: list[str] = field(default_factory=list)
    end_line: int = 0

    def __init_subclass__(cls, *, kind=None, header=None, grammar=None, batch_keywords=None,
                          header_value=None, extra_titles=None, definitions=None, exports=None,
                          not_runnable=None, **kwargs):
        """A kind declares its syntax in its class statement:
        ``class X(Dataset, kind=..., header=..., grammar=..., ...)`` sets the
        class attributes above; a class with a header joins :data:`KINDS`."""
        super().__init_subclass__(**kwargs)
        for attr, value in (("KIND", kind), ("HEADER", header), ("GRAMMAR", grammar),
                            ("BATCH_KEYWORDS", batch_keywords), ("HEADER_VALUE", header_value),
                            ("EXTRA_TITLES", extra_titles), ("DEFINITIONS", definitions),
                            ("EXPORTS", exports), ("NOT_RUNNABLE", not_runnable)):
            if value is not None:
                setattr(cls, attr, tuple(value) if attr in ("BATCH_KEYWORDS", "EXTRA_TITLES") else value)
        if header:
            KINDS.append(cls)

    @property
    def where(self) -> dict:
        """Keyword arguments for :meth:`FlixpyError.located`."""
        return {"file": self.file, "line": self.line, "kind": self.KIND, "title": self.title}


# --------------------------------------------------------------------------- batch
@dataclass
class BatchStep:
    """One line ``Keyword : Title`` of a batch.

    ``kind`` is the dataset kind the keyword runs (a ``Dataset.KIND`` value),
    or ``"retain"`` for ``Retain Matrix`` lines (``title`` is then a matrix title).
    """

    keyword: str
    kind: str
    title: str
    line: int


@dataclass
class Batch(Dataset, kind="batch", header="BATCH MODE INSTRUCTIONS", grammar="batch",
            not_runnable="a batch cannot run another batch"):
    steps: list[BatchStep] = field(default_factory=list)

    @property
    def retained(self) -> list[BatchStep]:
        return [s for s in self.steps if s.kind == "retain"]


# ----------------------------------------------------------------- flight vehicle
@dataclass
class Engine:
    """One TVC engine (five lines of the vehicle dataset)."""

    name: str                 # e.g. "TVC Upper Right"
    type: str                 # "Gimbaling", "Throttling" or "Single_Gimbal"
    thrust_nominal_lb: float
    thrust_max_lb: float
    mount_pitch_deg: float    # Dyn: mounting (trim) angle in pitch
    mount_yaw_deg: float      # Dzn
    max_pitch_deg: float      # Dymax: max deflection from mount
    max_yaw_deg: float        # Dzmax
    mass_slug: float
    inertia_slugft2: float    # about the gimbal
    arm_ft: float             # engine CG to gimbal
    gimbal_ft: np.ndarray     # (x, y, z) in vehicle reference axes
    line: int = 0


@dataclass
class Gyro:
    axis: str                 # "Roll", "Pitch" or "Yaw"
    kind: str                 # "Attitude" or "Rate"
    location_ft: np.ndarray
    line: int = 0


@dataclass
class Accelerometer:
    axis: str                 # "X", "Y" or "Z"
    kind: str                 # "Position", "Velocity" or "Acceleration"
    location_ft: np.ndarray
    line: int = 0


@dataclass
class Vane:
    location_ft: np.ndarray
    line: int = 0


@dataclass
class SloshMode:
    """Spring-mass slosh mode; frequencies are given at 1 g."""

    name: str                 # first word of the label, e.g. "LOX"
    mass_slug: float
    freq_y_1g_rps: float
    freq_z_1g_rps: float
    damping_y: float
    damping_z: float          # equal to damping_y when one value is given
    location_ft: np.ndarray
    line: int = 0


@dataclass
class Disturbance:
    """Line 8 of the vehicle dataset.

    ``kind`` is ``"gust"`` (``Gust AZ EL``: azimuth and elevation in deg),
    ``"force"`` (``Force ux uy uz  x y z``: a force input in lb along the
    direction (ux, uy, uz), applied at (x, y, z) ft) or ``"torque"``
    (``Torque ux uy uz``: a torque input in ft-lb about that axis), or
    ``"none"``.
    """

    kind: str = "none"
    azimuth_deg: float = 0.0
    elevation_deg: float = 0.0
    direction: np.ndarray = field(default_factory=lambda: np.zeros(3))
    location_ft: np.ndarray = field(default_factory=lambda: np.zeros(3))
    line: int = 0


@dataclass
class AeroCoefficients:
    """The six aero lines, per degree (rates per deg/s), names as printed.

    Each attribute is a dict from the printed coefficient name to its value,
    in the printed order:

    - axial (along -X): Cao, Ca_alf, PCa/PV, PCa/Ph, Ca_alfdot, Ca_q, Ca_bet
    - side (along Y): Cyo, Cy_bet, Cy_r, Cy_alf, Cy_p, Cy_betdot, Cy_V
    - normal (along Z): Czo, Cz_alf, Cz_q, Cz_bet, PCz/Ph, Cz_alfdot, PCz/PV
    - roll: Clo, Cl_beta, Cl_betdot, Cl_p, Cl_r, Cl_alfa
    - pitch: Cmo, Cm_alfa, Cm_alfdot, Cm_bet, Cm_q, PCm/PV, PCm/Ph
    - yaw: Cno, Cn_beta, Cn_betdot, Cn_p, Cn_r, Cn_alfa
    """

    NAMES: ClassVar[dict[str, tuple[str, ...]]] = {
        "axial": ("Cao", "Ca_alf", "PCa/PV", "PCa/Ph", "Ca_alfdot", "Ca_q", "Ca_bet"),
        "side": ("Cyo", "Cy_bet", "Cy_r", "Cy_alf", "Cy_p", "Cy_betdot", "Cy_V"),
        "normal": ("Czo", "Cz_alf", "Cz_q", "Cz_bet", "PCz/Ph", "Cz_alfdot", "PCz/PV"),
        "roll": ("Clo", "Cl_beta", "Cl_betdot", "Cl_p", "Cl_r", "Cl_alfa"),
        "pitch": ("Cmo", "Cm_alfa", "Cm_alfdot", "Cm_bet", "Cm_q", "PCm/PV", "PCm/Ph"),
        "yaw": ("Cno", "Cn_beta", "Cn_betdot", "Cn_p", "Cn_r", "Cn_alfa"),
    }
    axial: dict[str, float] = field(default_factory=dict)
    side: dict[str, float] = field(default_factory=dict)
    normal: dict[str, float] = field(default_factory=dict)
    roll: dict[str, float] = field(default_factory=dict)
    pitch: dict[str, float] = field(default_factory=dict)
    yaw: dict[str, float] = field(default_factory=dict)

    def __getitem__(self, name: str) -> float:
        """Any coefficient by its printed name, e.g. ``aero["Cz_alf"]``."""
        for group in (self.axial, self.side, self.normal, self.roll, self.pitch, self.yaw):
            if name in group:
                return group[name]
        raise KeyError(name)


@dataclass
class FlightVehicle(Dataset, kind="flight vehicle", header="FLIGHT VEHICLE INPUT DATA",
                    grammar="flight_vehicle", batch_keywords=("Flight Vehicle",)):
    """FLIGHT VEHICLE INPUT DATA.  Units: slug, ft, s, lb; angles in deg."""

    flags: list[str] = field(default_factory=list)   # e.g. ["Body Axes Output", "Attitude=Rate Integral"]
    attitude: str = "rate integral"                  # "rate integral" or "euler"
    axes: str = "body"
    mass_slug: float = 0.0
    gravity_ftps2: float = 32.174
    earth_radius_ft: float = 0.0
    inertia_slugft2: np.ndarray = field(default_factory=lambda: np.zeros(6))  # Ixx Iyy Izz Ixy Ixz Iyz
    cg_ft: np.ndarray = field(default_factory=lambda: np.zeros(3))
    mach: float = 0.0
    velocity_ftps: float = 0.0
    qbar_psf: float = 0.0
    altitude_ft: float = 0.0
    vdot_ftps2: float = 0.0                          # inertial acceleration Vo_dot
    accel_ftps2: np.ndarray = field(default_factory=lambda: np.zeros(3))   # sensed Ax Ay Az
    alpha_deg: float = 0.0
    beta_deg: float = 0.0
    alpha_dot_dps: float = 0.0
    beta_dot_dps: float = 0.0
    euler_deg: np.ndarray = field(default_factory=lambda: np.zeros(3))     # phi, theta, psi
    rates_dps: np.ndarray = field(default_factory=lambda: np.zeros(3))     # P, Q, R
    disturbance: Disturbance = field(default_factory=Disturbance)
    sref_ft2: float = 0.0
    cbar_ft: float = 0.0
    span_ft: float = 0.0
    mrc_ft: np.ndarray = field(default_factory=lambda: np.zeros(3))
    drho_dh: float = 0.0                             # slug/ft^4
    aero: AeroCoefficients = field(default_factory=AeroCoefficients)
    twd: bool = False                                # "WITH TWD"
    engines: list[Engine] = field(default_factory=list)
    gyros: list[Gyro] = field(default_factory=list)
    accelerometers: list[Accelerometer] = field(default_factory=list)
    vanes: list[Vane] = field(default_factory=list)
    slosh: list[SloshMode] = field(default_factory=list)
    n_bending: int = 0
    modal_title: Ref | None = None                   # title of a MODAL DATA dataset
    #: field name (``"velocity_ftps"``, ``"inertia_slugft2"``, ``"aero.pitch"``, ...) -> the
    #: line holding its value, for messages about the value
    value_lines: dict[str, int] = field(default_factory=dict)


# --------------------------------------------------------------------- modal data
@dataclass
class FlexMode:
    """One flex mode: frequency, damping, generalized mass and mode shapes.

    ``shapes`` maps a location label (as written: ``"TVC Engine No: 1"``,
    ``"Gyro No 1"``, ``"Acceleromet No 2"``, ``"Vane No 1"``, ``"Slosh LOX"``)
    to six numbers: translations along x, y, z (ft/ft) then rotations about
    x, y, z (rad/ft).
    """

    number: int
    freq_rps: float
    damping: float
    gen_mass_slug: float
    shapes: dict[str, np.ndarray] = field(default_factory=dict)
    line: int = 0


@dataclass
class ModalData(Dataset, kind="modal data", header="MODAL DATA", grammar="modal_data",
                not_runnable="modal data is not run by itself; a flight-vehicle dataset refers to "
                             "it by title"):
    modes: list[FlexMode] = field(default_factory=list)


# ---------------------------------------------------------------------- actuator
@dataclass
class HydraulicActuatorB(Dataset, kind="actuator", header="ACTUATOR INPUT DATA", grammar="actuator",
                         batch_keywords=("Actuator Model",), header_value=True):
    """ACTUATOR INPUT DATA ... HYDRAULIC TYPE B (units as printed)."""

    actuator_type: str = "HYDRAULIC TYPE B"
    compensator_order: int = 0
    compensator_coefficients: list[float] = field(default_factory=list)
    Kav: float = 0.0     # amplifier + torque motor gain (ft-lb/rad)
    Kact: float = 0.0    # power valve and actuator gain (ft/s per ft-lb)
    Kt: float = 0.0      # piston ram stiffness (lb/ft)
    R: float = 0.0       # ram moment arm about the gimbal (ft)
    Ie: float = 0.0      # engine inertia about gimbal (slug ft^2)
    Be: float = 0.0      # engine viscous damping (ft-lb-s)
    Kb: float = 0.0      # gimbal bearing spring (ft-lb/rad)
    Kl: float = 0.0      # engine mount structural stiffness (lb/ft)
    Tc: float = 0.0      # differential pressure feedback time constant (s)
    Kdpf: float = 0.0    # DPF linearization gain (ft-lb/lb)
    Kfb: float = 0.0     # position feedback gain (rad/ft)


# ------------------------------------------------------------ transfer functions
@dataclass
class TFBlock:
    """One block: numerator and denominator, highest power first."""

    number: int
    numerator: list[float]
    denominator: list[float]
    comment: str = ""
    line: int = 0


@dataclass
class Gain3:
    """A ``to from gain`` triple of a transfer-function wiring section;
    ``comment`` is the text after the gain (``Km_q``)."""

    to: int
    source: int
    gain: float
    line: int = 0
    comment: str = ""


@dataclass
class TransferFunctions(Dataset, kind="transfer functions", header="SYSTEM OF TRANSFER FUNCTIONS",
                        grammar="transfer_functions", batch_keywords=("Transf-Function", "Transf-Functions"),
                        definitions=True):
    domain: str = "Continuous"
    blocks: list[TFBlock] = field(default_factory=list)
    from_inputs: list[Gain3] = field(default_factory=list)   # block <- system input
    from_blocks: list[Gain3] = field(default_factory=list)   # block <- block output
    to_outputs: list[Gain3] = field(default_factory=list)    # system output <- block
    input_labels: list[str] = field(default_factory=list)
    output_labels: list[str] = field(default_factory=list)


# ---------------------------------------------------------- system modification
@dataclass
class SystemModification(Dataset, kind="system modification",
                         header="CREATE A NEW SYSTEM FROM AN OLD SYSTEM", grammar="system_modification",
                         batch_keywords=("System Modification",),
                         extra_titles=("the title of the old system",)):
    """CREATE A NEW SYSTEM FROM AN OLD SYSTEM.  Indices are 1-based; ``None``
    means keep all in their order."""

    old: Ref | None = None
    operation: str = ""
    inputs: list[int] | None = None
    states: list[int] | None = None
    outputs: list[int] | None = None
    inputs_line: int = 0
    states_line: int = 0
    outputs_line: int = 0


# ------------------------------------------------------------- interconnection
@dataclass
class Connection:
    """One explicit connection line; indices 1-based.

    - section ``"inputs"``: system input ``source`` -> subsystem input ``dest``
    - section ``"outputs"``: subsystem output ``source`` -> system output ``dest``
    - section ``"link"``: subsystem output ``source`` -> other subsystem input ``dest``
    """

    source: int
    dest: int
    gain: float
    line: int = 0


@dataclass
class Section:
    """A connection section: its header, then explicit lines or one Via Matrix.

    ``kind`` is ``"inputs"`` (SYSTEM INPUTS TO SUBSYSTEM k), ``"outputs"``
    (SYSTEM OUTPUTS FROM SUBSYSTEM k) or ``"link"`` (SUBSYSTEM NO k GOES TO
    SUBSYSTEM NO m).  ``subsystem`` is k; ``to_subsystem`` is m for links.
    ``via`` is a matrix name (``"TVC"``, ``"I30"``) with ``via_sign`` +1/-1.
    """

    kind: str
    subsystem: int
    to_subsystem: int | None = None
    connections: list[Connection] = field(default_factory=list)
    via: Ref | None = None
    via_sign: float = 1.0
    comment: str = ""
    line: int = 0


@dataclass
class Interconnection(Dataset, kind="interconnection", header="INTERCONNECTION OF SYSTEMS",
                      grammar="interconnection", batch_keywords=("System Connection",), definitions=True):
    subsystems: list[Ref] = field(default_factory=list)      # Title 1..K
    sections: list[Section] = field(default_factory=list)
    input_labels: list[str] = field(default_factory=list)
    output_labels: list[str] = field(default_factory=list)
    n_inputs: int = 0
    n_outputs: int = 0
    inputs_line: int = 0
    outputs_line: int = 0


# --------------------------------------------------------------------------- LQR
@dataclass
class LQRDesign(Dataset, kind="LQR design",
                header="LINEAR QUADRATIC REGULATOR STATE-FEEDBACK CONTROL DESIGN", grammar="lqr_design",
                batch_keywords=("LQR Control Design",)):
    plant: Ref | None = None
    criterion: str = ""              # e.g. "Criteria Optimization Output is Matrix C"
    q_name: Ref | None = None
    q_title: str = ""
    r_name: Ref | None = None
    r_title: str = ""
    method: str = ""                 # e.g. "Continuous LQR Solution Using Laub Method"
    gain_name: str = ""
    gain_title: str = ""
    gain_line: int = 0


# ----------------------------------------------------------------- mixing logic
@dataclass
class MixingLogic(Dataset, kind="mixing logic", header="MIXING LOGIC MATRIX DATA", grammar="mixing_logic",
                  batch_keywords=("Mixing Matrix",)):
    """MIXING LOGIC MATRIX DATA.  ``directions`` are (code, description), e.g.
    ("P-dot", "Roll Acceleration About X Axis")."""

    matrix_name: str = ""
    vehicle: Ref | None = None
    directions: list[tuple[str, str]] = field(default_factory=list)
    directions_line: int = 0
    direction_lines: list[int] = field(default_factory=list)    # the line of each direction


# ---------------------------------------------------------------------- export
@dataclass
class MatlabConversion(Dataset, kind="Matlab conversion", header="CONVERT TO MATLAB FORMAT",
                       grammar="matlab_conversion", batch_keywords=("To Matlab Format",), exports=True):
    """CONVERT TO MATLAB FORMAT.  ``what`` is ``"System"`` or ``"Matrix"``;
    ``filename_line`` is the line of ``filename`` (0: not read from a file)."""

    what: str = "System"
    matrix_name: str = ""
    filename: str = ""
    what_line: int = 0
    filename_line: int = 0


# ------------------------------------------------------------------ dispersion
@dataclass
class DispersedParameter:
    """One line ``KIND ['TITLE'] FIELD : DISTRIBUTION`` of a dispersion dataset.

    The value of a case is the nominal value (the input file's) plus a
    delta: ``nominal + delta`` (absolute) or ``nominal * (1 + delta)``
    (``relative``: the line's numbers carry ``%``; ``delta`` is then a
    fraction).  ``distribution`` is

    - ``"uniform"``: delta uniform on ``[low, high]``;
    - ``"normal"``: delta normal with mean 0 and standard deviation
      ``sigma``, truncated to ``+-truncation * sigma`` when ``truncation``
      is given;
    - ``"vertex"``: delta ``low`` or ``high``, every combination of the
      vertex parameters is a case.
    """

    kind: str                      # a dataset KIND ("flight vehicle")
    title: str | None              # None: the input file's only dataset of the kind
    field: str                     # as written ("slosh LOX damping")
    distribution: str              # "uniform", "normal" or "vertex"
    relative: bool = False
    low: float = 0.0
    high: float = 0.0
    sigma: float = 0.0
    truncation: float | None = None
    text: str = ""                 # the line as written
    line: int = 0


@dataclass
class Dispersion(Dataset, kind="dispersion", header="DISPERSION ANALYSIS", grammar="dispersion",
                 not_runnable="a dispersion analysis is run by 'flixpy dispersions FILE', not by a "
                              "batch"):
    """DISPERSION ANALYSIS: Monte Carlo and vertex cases of one system of
    another input file (``docs/dispersions.md``).

    ``input_file`` is relative to the dispersion file's folder;
    ``n_cases`` is the number of Monte Carlo draws (each run at every
    vertex corner); ``target`` is (probability, confidence) of the
    order-statistics statement; ``requirements`` a TOML requirements file
    (relative to the dispersion file), or None.
    """

    input_file: Ref | None = None
    system: Ref | None = None
    closure: int = 1
    n_cases: int = 0
    seed: int | None = None
    requirements: Ref | None = None
    target: tuple[float, float] = (0.99865, 0.90)
    n_frequencies: int | None = None
    parameters: list[DispersedParameter] = field(default_factory=list)
    keyword_lines: dict[str, int] = field(default_factory=dict)
