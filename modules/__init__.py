"""The shipped modules (module folders and graphs): data, found through the package."""
from pathlib import Path

MODULES_DIR = Path(__file__).resolve().parent
