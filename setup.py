"""Which folders of the checkout install as which package, with which data (pyproject.toml has the rest).

The top-level folders of the checkout install under one name, ``modpilot.*``, so that nothing
generic lands in site-packages: ``sitl/`` is ``modpilot.sitl``, ``modules/`` (the shipped
module folders and graphs) ``modpilot.modules``. Every folder below them whose dotted name
is importable is listed as a package too (setuptools asks that of folders holding data);
its data are the files that are not Python. Computed from the tree: a new module folder,
scenario or mission ships without an edit here. ``tests/test_wheel.py`` builds the wheel,
installs it outside the checkout and flies it.
"""
from pathlib import Path

from setuptools import setup

ROOT = Path(__file__).resolve().parent
TOP = {  # package -> folder of the checkout
    "modpilot": "modpilot",
    "modpilot.aircraft": "aircraft",
    "modpilot.mavlink_defs": "mavlink_defs",
    "modpilot.sitl": "sitl",
    "modpilot.companion": "companion",
    "modpilot.training": "training",
    "modpilot.modules": "modules",
}
DATA_SUFFIXES = {".xml", ".toml", ".json", ".md", ".pt", ".csv", ".png", ".waypoints"}
SKIP = {"__pycache__"}


def _packages() -> tuple[list[str], dict[str, str], dict[str, list[str]]]:
    packages, folders, data = [], {}, {}
    for package, folder in TOP.items():
        folders[package] = folder
        for sub in [ROOT / folder, *sorted(p for p in (ROOT / folder).rglob("*") if p.is_dir())]:
            rel = sub.relative_to(ROOT / folder)
            if any(part in SKIP or part.startswith(".") for part in rel.parts):
                continue
            if not all(part.isidentifier() for part in rel.parts):
                continue  # not importable: its files ship as data of the nearest importable folder (below)
            name = ".".join([package, *rel.parts])
            packages.append(name)
            files = []
            for f in sorted(sub.rglob("*")):
                inner = f.relative_to(sub)
                if (f.is_file() and f.suffix in DATA_SUFFIXES and not any(p in SKIP for p in inner.parts)
                        and (len(inner.parts) == 1 or not all(p.isidentifier() for p in inner.parts[:-1][:1]))):
                    files.append(str(inner))
            if files:
                data[name] = files
    return packages, folders, data


PACKAGES, PACKAGE_DIR, PACKAGE_DATA = _packages()
setup(packages=PACKAGES, package_dir=PACKAGE_DIR, package_data=PACKAGE_DATA)
