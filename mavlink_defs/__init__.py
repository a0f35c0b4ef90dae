"""modpilot's MAVLink dialect and the wire conventions both sides share.

* ``modpilot.xml``: common.xml plus our messages (ids 45100-45199), and ``modpilot.py``, the
  Python module mavgen generates from it (``python -m modpilot.mavlink_defs.generate``; committed,
  and a test checks it is what mavgen makes). Use it by passing it in:
  ``from mavlink_defs import modpilot as dialect`` -- never ``mavutil.set_dialect``.
* ``identity``: who is who (sysids, compids, ``BROADCAST``), ``ports(instance)``, the SITL's
  lock port, the vehicle's own parameters (MP_AIRCRAFT, MP_RUN_ID).
* ``flight_modes``: the names of the flight modes a pilot can select ("manual", "stabilised"),
  dialect-free (the in-process world imports it).
* ``modes``: our dialect's enums as Python enums -- HEARTBEAT ``CustomMode`` (and the selectable
  ``FLIGHT_MODES`` -> CustomMode, the DO_SET_MODE encoding and its decoder), mission ``Phase``,
  ``Termination`` (built from the dialect, so no side restates a number).
* ``manual_control``: stick commands <-> MANUAL_CONTROL (x, y, z, r), and the one ``clip``.
* ``telemetry``: GLOBAL_POSITION_INT, ATTITUDE, HOME_POSITION <-> SI, encode and decode side by side.
* ``framing``: ``pack`` (a message's bytes with the sender's sequence number advanced) and
  ``DatagramParser`` (one datagram parsed on its own, bad parts counted by reason).
* ``signing``: the signing key file, the signing clock's epoch, signature checks.
* ``tlog``: the .tlog writer and reader (the SITL and the monitor write, records read).
* ``port_holder``: who holds a busy port, for the error message.
* ``udp``: ``UdpEndpoint``, the one MAVLink UDP socket (loopback by default, 1 MiB receive
  buffer, bounded drain, per-datagram parsing, ``PortInUse``) of the SITL, companion and monitor.

Every side (sitl, companion, training, the ``modpilot`` tools) imports these and copies none;
``tests/mavlink_defs/test_no_literals.py`` fails on a sysid, port or mode number written elsewhere.

``DEFS_DIR`` is the folder that holds the XML definitions.
"""
from pathlib import Path

DEFS_DIR = Path(__file__).resolve().parent

__all__ = ["DEFS_DIR"]
