"""modpilot's MAVLink dialect and the wire conventions both sides share.

* ``modpilot.xml``: common.xml plus our messages (ids 45100-45199), and ``modpilot.py``, the
  Python module mavgen generates from it (``python -m modpilot.mavlink_defs.generate``; committed,
  and a test checks it is what mavgen makes). Use it by passing it in:
  ``from mavlink_defs import modpilot as dialect`` -- never ``mavutil.set_dialect``.
* ``manual_control``: stick commands <-> MANUAL_CONTROL (x, y, z, r).
* ``framing.pack``: a message's bytes with the sender's sequence number advanced.

``DEFS_DIR`` is the folder that holds the XML definitions.
"""
from pathlib import Path

DEFS_DIR = Path(__file__).resolve().parent

__all__ = ["DEFS_DIR"]
