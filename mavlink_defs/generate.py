"""Generate ``mavlink_defs/modpilot.py`` from ``modpilot.xml`` with pymavlink's mavgen.

    python -m modpilot.mavlink_defs.generate [--output PATH]

``common.xml`` (and what it includes) is taken from the installed pymavlink, copied beside
``modpilot.xml`` in a temporary folder, so that nothing is written into site-packages.
The generated module is committed; a test checks that regenerating gives the same file.
"""
from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

DEFS_DIR = Path(__file__).resolve().parent
XML = DEFS_DIR / "modpilot.xml"
OUTPUT = DEFS_DIR / "modpilot.py"


def generate(output: Path = OUTPUT) -> Path:
    import pymavlink
    from pymavlink.generator import mavgen

    source = Path(pymavlink.__file__).parent / "dialects" / "v20"
    with tempfile.TemporaryDirectory(prefix="modpilot-mavgen-") as tmp:
        for name in ("common.xml", "standard.xml", "minimal.xml"):
            shutil.copy(source / name, tmp)
        shutil.copy(XML, tmp)
        opts = mavgen.Opts(str(Path(tmp) / "modpilot"), wire_protocol="2.0", language="Python3",
                           validate=True, strict_units=False)
        if not mavgen.mavgen(opts, [str(Path(tmp) / "modpilot.xml")]):
            raise RuntimeError(f"mavgen failed on {XML}")
        shutil.copy(Path(tmp) / "modpilot.py", output)
    return output


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--output", type=Path, default=OUTPUT)
    print(f"wrote {generate(p.parse_args().output)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
