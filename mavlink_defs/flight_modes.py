"""The flight modes a pilot can select, by name: the one list every side uses.

"manual" (the paper's direct stick, the default) and "stabilised" (roll / pitch targets flown by
the vehicle's inner loops, ``sitl.stabilised``) are the names of ``sitl.World``'s API, of the
SITL's ``--modes`` and of a module contract's ``flight_mode`` (``companion.contract.FLIGHT_MODES``
agrees: tests/mavlink_defs/test_modes.py). Their HEARTBEAT numbers are the dialect's
(``mavlink_defs.modes.FLIGHT_MODES``: CustomMode MANUAL, STABILISED); this module imports no
dialect, so that the in-process world and training load it at no cost.
"""
from __future__ import annotations

import difflib

FLIGHT_MODE_NAMES: tuple[str, ...] = ("manual", "stabilised")
MANUAL, STABILISED = FLIGHT_MODE_NAMES
DEFAULT_FLIGHT_MODE = MANUAL
# "auto": the vehicle flies its uploaded plan (sitl.plan), its items flown by the companion through the
# stabilised mode's loops -- a mode of the vehicle, not of the world or of a module's contract
AUTO = "auto"


class UnknownFlightMode(ValueError):
    """A flight-mode name that is not one of :data:`FLIGHT_MODE_NAMES`."""


def check_flight_mode(name: str) -> str:
    """``name`` when it is a flight mode; else :class:`UnknownFlightMode` with a did-you-mean."""
    if name in FLIGHT_MODE_NAMES:
        return name
    close = difflib.get_close_matches(str(name), FLIGHT_MODE_NAMES, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise UnknownFlightMode(f"flight mode {name!r} is not a flight mode.{hint} Expected one of "
                            f"{', '.join(FLIGHT_MODE_NAMES)}")
