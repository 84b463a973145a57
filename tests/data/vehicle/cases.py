"""Test vehicles of the Space-Plane example (values of the reconstructed
Design_T20.Inp and Space_Plane_T82.Inp, copied into this folder).

If the lead's parser ``flixpy.inp.parse_file`` is importable, the datasets are
read from the .Inp copies; otherwise they are built here from the same values,
so the vehicle tests do not depend on the parser being finished.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flixpy.datasets import (AeroCoefficients, Accelerometer, Disturbance, Engine, FlexMode,
                             FlightVehicle, Gyro, MixingLogic, ModalData, Ref, SloshMode, Vane)

HERE = Path(__file__).resolve().parent
T20_FILE = HERE / "Design_T20.Inp"
T82_FILE = HERE / "Space_Plane_T82.Inp"
T20_TITLE = "Space-Plane Launch Vehicle at T=20 sec Design Model"
T82_TITLE = "Space-Plane Launch Vehicle at T=82 sec (Max-Q), with Slosh and Flex"
MODAL_TITLE = "Space-Plane Launch Vehicle Pitch Flex Modes"
DIRECTIONS = [("P-dot", "Roll Acceleration About X Axis"),
              ("Q-dot", "Pitch Acceleration About Y Axis"),
              ("R-dot", "Yaw Acceleration About Z Axis")]

# 60-degree ring of six gimbals (Upper Right, Right, Low Right, Low Left, Left, Upper Left)
GIMBALS = [(-173.5, 5.416, -9.381), (-173.5, 10.833, 0.0), (-173.5, 5.416, 9.381),
           (-173.5, -5.416, 9.381), (-173.5, -10.833, 0.0), (-173.5, -5.416, -9.381)]
NAMES = ["TVC Upper Right", "TVC Right", "TVC Low Right", "TVC Low Left", "TVC Left",
         "TVC Upper Left"]


def _try_parse(path: Path):
    try:
        from flixpy.inp import parse_file  # noqa: F401
    except Exception:
        return None
    try:
        return parse_file(str(path))
    except Exception:
        return None


def _find(datasets, kind_cls, title):
    for ds in getattr(datasets, "datasets", datasets):
        if isinstance(ds, kind_cls) and ds.title.strip() == title:
            return ds
    return None


def _aero(axial, side, normal, roll, pitch, yaw) -> AeroCoefficients:
    N = AeroCoefficients.NAMES
    return AeroCoefficients(axial=dict(zip(N["axial"], axial)), side=dict(zip(N["side"], side)),
                            normal=dict(zip(N["normal"], normal)), roll=dict(zip(N["roll"], roll)),
                            pitch=dict(zip(N["pitch"], pitch)), yaw=dict(zip(N["yaw"], yaw)))


def _engines(thrust):
    return [Engine(name=NAMES[k], type="Gimbaling", thrust_nominal_lb=thrust, thrust_max_lb=thrust,
                   mount_pitch_deg=-5.0, mount_yaw_deg=0.0, max_pitch_deg=10.0, max_yaw_deg=10.0,
                   mass_slug=63.8, inertia_slugft2=690.0, arm_ft=3.70,
                   gimbal_ft=np.array(GIMBALS[k])) for k in range(6)]


def t20_vehicle() -> FlightVehicle:
    """The T=20 s design vehicle (rigid body, 6 engines, NO TWD, gust 45/90)."""
    parsed = _try_parse(T20_FILE)
    if parsed is not None:
        ds = _find(parsed, FlightVehicle, T20_TITLE)
        if ds is not None:
            return ds
    return FlightVehicle(
        title=T20_TITLE, file="Design_T20.Inp", line=29,
        flags=["Body Axes Output", "Attitude=Rate Integral"], attitude="rate integral",
        mass_slug=58979.6, gravity_ftps2=32.17, earth_radius_ft=0.2089e8,
        inertia_slugft2=np.array([0.392e7, 0.7976e8, 0.79e8, 0.0, 0.0, 0.0]),
        cg_ft=np.array([-137.0, 0.0, 0.22]), mach=0.5, velocity_ftps=157.0, qbar_psf=28.0,
        altitude_ft=1576.0, vdot_ftps2=41.4, accel_ftps2=np.array([41.4, 0.0, -0.2]),
        alpha_deg=0.64, beta_deg=0.0, euler_deg=np.array([0.0, 89.8, 0.0]),
        rates_dps=np.zeros(3),
        disturbance=Disturbance(kind="gust", azimuth_deg=45.0, elevation_deg=90.0),
        sref_ft2=3500.0, cbar_ft=45.9, span_ft=86.0, mrc_ft=np.array([-123.17, 0.0, 2.9]),
        drho_dh=0.0,
        aero=_aero([0.0333, -3.491e-5, 0, 0, 0, 0, 0], [0, -0.044, 0, 0, 0, 0, 0],
                   [0.0959, -0.0547, 0, 0, 0, 0, 0], [0, -0.0013, 0, 0, 0, 0],
                   [0.0034, -0.0063, 0, 0, 0, 0, 0], [0, 8.552e-4, 0, 0, 0, 0]),
        twd=False, engines=_engines(408755.0))


def t82_vehicle() -> FlightVehicle:
    """The T=82 s (Max-Q) analysis vehicle: TWD, 3 rate gyros, 2 accelerometers,
    1 vane, 2 slosh modes, 5 bending modes."""
    parsed = _try_parse(T82_FILE)
    if parsed is not None:
        ds = _find(parsed, FlightVehicle, T82_TITLE)
        if ds is not None:
            return ds
    loc = np.array([-10.0, 0.0, 0.0])
    return FlightVehicle(
        title=T82_TITLE, file="Space_Plane_T82.Inp", line=140,
        flags=["Body Axes Output", "Attitude=Rate Integral"], attitude="rate integral",
        mass_slug=46000.0, gravity_ftps2=32.17, earth_radius_ft=0.2089e8,
        inertia_slugft2=np.array([0.335e7, 0.690e8, 0.685e8, 0.0, 0.0, 0.0]),
        cg_ft=np.array([-139.0, 0.0, 0.22]), mach=1.16, velocity_ftps=1129.0, qbar_psf=470.0,
        altitude_ft=35000.0, vdot_ftps2=54.8, accel_ftps2=np.array([54.8, 0.0, 0.0]),
        alpha_deg=0.0, beta_deg=0.0, euler_deg=np.array([0.0, 60.0, 0.0]), rates_dps=np.zeros(3),
        disturbance=Disturbance(kind="gust", azimuth_deg=45.0, elevation_deg=90.0),
        sref_ft2=3500.0, cbar_ft=45.9, span_ft=86.0, mrc_ft=np.array([-123.17, 0.0, 2.9]),
        drho_dh=0.0,
        aero=_aero([0.060, -3.491e-5, 0, 0, 0, 0, 0], [0, -0.053, 0, 0, 0, 0, 0],
                   [0.0, -0.0588, 0, 0, 0, 0, 0], [0, -0.0013, 0, 0, 0, 0],
                   [0.0, -0.0063, 0, 0, 0, 0, 0], [0, 8.552e-4, 0, 0, 0, 0]),
        twd=True, engines=_engines(438502.0),
        gyros=[Gyro("Roll", "Rate", loc.copy()), Gyro("Pitch", "Rate", loc.copy()),
               Gyro("Yaw", "Rate", loc.copy())],
        accelerometers=[Accelerometer("Y", "Acceleration", np.array([-139.0, 0.0, 0.22])),
                        Accelerometer("Z", "Acceleration", np.array([-139.0, 0.0, 0.22]))],
        vanes=[Vane(loc.copy())],
        slosh=[SloshMode("LOX", 12200.0, 2.1, 2.1, 0.01, 0.01, np.array([-136.0, 0.0, 0.0])),
               SloshMode("LH2", 825.0, 2.4, 2.4, 0.03, 0.03, np.array([-62.0, 0.0, 0.0]))],
        n_bending=5, modal_title=Ref(MODAL_TITLE, 0))


def t82_modal() -> ModalData:
    """The (synthetic) MODAL DATA block of Space_Plane_T82.Inp."""
    parsed = _try_parse(T82_FILE)
    if parsed is not None:
        ds = _find(parsed, ModalData, MODAL_TITLE)
        if ds is not None:
            return ds
    lines = T82_FILE.read_text().splitlines()
    start = next(i for i, s in enumerate(lines) if s.startswith("MODAL DATA"))
    modes, cur = [], None
    for i in range(start + 2, len(lines)):
        s = lines[i]
        if s.startswith("CONVERT") or s.startswith("INTERCONNECTION"):
            break
        if s.startswith("!") or ":" not in s:
            continue
        label, _, vals = s.rpartition(":")
        nums = [float(t) for t in vals.split()]
        label = label.strip()
        if label.startswith("MODE #"):
            cur = FlexMode(number=int(label.split()[2]), freq_rps=nums[0], damping=nums[1],
                           gen_mass_slug=nums[2], line=i + 1)
            modes.append(cur)
        elif label.startswith("Number of Modes"):
            continue
        elif cur is not None:
            cur.shapes[label] = np.array(nums)
    return ModalData(title=MODAL_TITLE, file="Space_Plane_T82.Inp", line=start + 1, modes=modes)


def mixing_dataset(title="Mixing Logic for the Space-Plane at T=20 sec", vehicle_title=T20_TITLE):
    return MixingLogic(title=title, matrix_name="TVC", vehicle=Ref(vehicle_title, 0),
                       directions=list(DIRECTIONS), file="Design_T20.Inp", line=90,
                       directions_line=95)
