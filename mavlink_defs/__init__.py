"""modpilot's MAVLink dialect (``modpilot.xml``, which includes ``common.xml``).

``DEFS_DIR`` is the folder that holds the XML definitions.
"""
from pathlib import Path

DEFS_DIR = Path(__file__).resolve().parent

__all__ = ["DEFS_DIR"]
