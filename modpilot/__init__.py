"""modpilot: the face for people (the ``modpilot`` command)."""

__version__ = "0.1.0"

__all__ = ["__version__"]
