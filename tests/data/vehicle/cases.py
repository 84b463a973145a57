"""Test vehicles of the Space-Plane example, read with flixpy's parser from
the copies of the reconstructed Design_T20.Inp and Space_Plane_T82.Inp in
this folder (kept apart from examples/ so the vehicle tests stay pinned to
the seed reconstruction while the example evolves)."""

from __future__ import annotations

from pathlib import Path

from flixpy.datasets import FlightVehicle, MixingLogic, ModalData
from flixpy.inp import parse_file

HERE = Path(__file__).resolve().parent
T20_FILE = HERE / "Design_T20.Inp"
T82_FILE = HERE / "Space_Plane_T82.Inp"
T20_TITLE = "Space-Plane Launch Vehicle at T=20 sec Design Model"
T82_TITLE = "Space-Plane Launch Vehicle at T=82 sec (Max-Q), with Slosh and Flex"
MODAL_TITLE = "Space-Plane Launch Vehicle Pitch Flex Modes"
DIRECTIONS = [("P-dot", "Roll Acceleration About X Axis"),
              ("Q-dot", "Pitch Acceleration About Y Axis"),
              ("R-dot", "Yaw Acceleration About Z Axis")]


def _parsed(path: Path):
    return parse_file(path)          # fresh objects: some tests modify them


def t20_vehicle() -> FlightVehicle:
    return _parsed(T20_FILE).find(FlightVehicle, T20_TITLE)


def t82_vehicle() -> FlightVehicle:
    return _parsed(T82_FILE).find(FlightVehicle, T82_TITLE)


def t82_modal() -> ModalData:
    return _parsed(T82_FILE).find(ModalData, MODAL_TITLE)


def mixing_dataset(title="Mixing Logic for the Space-Plane at T=20 sec", vehicle_title=T20_TITLE):
    found = _parsed(T20_FILE).find(MixingLogic, title)
    if found is not None and found.vehicle.text == vehicle_title:
        return found
    return _parsed(T82_FILE).find(MixingLogic, title)
