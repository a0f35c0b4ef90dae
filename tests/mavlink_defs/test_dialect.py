"""Our dialect: generated, not hand-edited; ids that collide with nobody; every message round-trips."""
import re
from pathlib import Path

import pymavlink
import pytest

from modpilot.mavlink_defs import modpilot as dialect
from modpilot.mavlink_defs.generate import OUTPUT, XML, generate


def test_the_committed_module_is_what_mavgen_generates(tmp_path):
    fresh = generate(tmp_path / "modpilot.py")
    assert fresh.read_text() == OUTPUT.read_text(), "run: python -m modpilot.mavlink_defs.generate"


def test_our_message_ids_collide_with_no_shipped_dialect():
    ours = {int(i) for i in re.findall(r'<message id="(\d+)"', XML.read_text())}
    assert ours and all(45100 <= i < 45200 for i in ours)
    others = set()
    for xml in (Path(pymavlink.__file__).parent / "dialects" / "v20").glob("*.xml"):
        others |= {int(i) for i in re.findall(r'<message id="(\d+)"', xml.read_text())}
    assert not ours & others


def _value(kind: str, length: int):
    if kind == "char":
        return b"modpilot"[: max(1, min(length, 8))]  # char[] fields are given as bytes, read as str
    scalar = 1.5 if kind in ("float", "double") else 3
    return [scalar] * length if length else scalar


@pytest.mark.parametrize("msg_id", sorted(dialect.mavlink_map))
def test_every_message_of_the_dialect_round_trips(msg_id):
    cls = dialect.mavlink_map[msg_id]
    names = cls.fieldnames
    types = dict(zip(cls.fieldnames, cls.fieldtypes))
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    kwargs = {f: _value(types[f], lengths.get(f, 0)) for f in names}
    msg = cls(**kwargs)
    encoder = dialect.MAVLink(None, srcSystem=1, srcComponent=191)
    decoded = dialect.MAVLink(None).decode(bytearray(msg.pack(encoder)))
    assert decoded.get_type() == msg.get_type()
    for f in names:
        got, want = getattr(decoded, f), kwargs[f]
        if isinstance(want, bytes):
            assert got == want.decode(), f
        elif isinstance(want, float):
            assert got == pytest.approx(want)
        elif isinstance(want, list):
            assert list(got) == pytest.approx(want)
        else:
            assert got == want, f
