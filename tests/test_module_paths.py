"""Shipped modules name no machine's paths: a card or contract with /root/..., /home/... or the
checkout's own folder would not be true on anyone else's machine (relative or ~ paths only)."""
import re
from pathlib import Path

MODULES = Path(__file__).resolve().parents[1] / "modules"
ABSOLUTE = re.compile(r"(?<![\w.~])/(root|home|Users|work|tmp|opt|srv|mnt)/")


def test_no_shipped_module_file_holds_an_absolute_machine_path():
    offenders = []
    for path in sorted(MODULES.rglob("*")):
        if path.suffix not in (".md", ".json", ".toml", ".csv") or not path.is_file():
            continue
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if ABSOLUTE.search(line):
                offenders.append(f"{path.relative_to(MODULES)}:{n}: {line.strip()[:120]}")
    assert not offenders, "absolute paths in shipped modules:\n" + "\n".join(offenders[:20])
