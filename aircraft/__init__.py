"""The JSBSim aircraft of our own (data, installed with the package).

Each aircraft is a folder ``<name>/<name>.xml`` with its engine files in
``<name>/Engines/`` (JSBSim looks there before the engine path). ``AIRCRAFT_DIR``
is the folder to hand JSBSim as its aircraft path.
"""
from pathlib import Path

AIRCRAFT_DIR = Path(__file__).resolve().parent

__all__ = ["AIRCRAFT_DIR"]
