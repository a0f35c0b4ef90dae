"""Shipped TOML data by name, or any file by path: the one lookup, with a "did you mean".

Missions (``companion/missions/``), scenarios (``sitl/scenarios/``) and suites
(``training/suites/``) are each a folder of ``<name>.toml`` files. A name without a suffix is a
shipped file of that folder; anything with a suffix is a path, taken as it is. An unknown name
fails with the closest shipped names and the list of them, in the error type of the caller.

This module sits below every layer (it imports only the standard library), so ``sitl``,
``companion`` and ``training`` all use it without importing one another
(``tests/test_layers.py``).
"""
from __future__ import annotations

import difflib
import tomllib
from pathlib import Path


def toml_names(folder: Path) -> list[str]:
    """The names of the shipped ``.toml`` files of ``folder``, sorted."""
    return sorted(p.stem for p in Path(folder).glob("*.toml"))


def named_toml(name_or_path: str | Path, folder: Path, what: str, error: type[Exception],
               or_path: str = "a .toml path") -> Path:
    """The file ``folder/<name>.toml`` of a shipped name, or ``name_or_path`` itself when it has a
    suffix. An unknown name raises ``error``: "unknown <what> 'x'. Did you mean ...? Expected one
    of [...] or <or_path>"."""
    path = Path(name_or_path)
    if path.suffix:
        return path
    path = Path(folder) / f"{name_or_path}.toml"
    if not path.is_file():
        names = toml_names(folder)
        close = difflib.get_close_matches(str(name_or_path), names, n=2)
        hint = f" Did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
        raise error(f"unknown {what} {str(name_or_path)!r}.{hint} Expected one of {names} or {or_path}")
    return path


def read_toml(path: Path, what: str, error: type[Exception]) -> dict:
    """The data of TOML file ``path``; a missing or malformed file raises ``error``."""
    try:
        return tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise error(f"cannot read {what} file {path}: {exc}") from exc


__all__ = ["named_toml", "read_toml", "toml_names"]
