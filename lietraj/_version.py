"""lietraj's version, from one source: the ``version`` of pyproject.toml.

Installed (also ``pip install -e``), the distribution's metadata holds it; a source tree that
is on ``sys.path`` without being installed reads it from its pyproject.toml.
"""

from __future__ import annotations

import tomllib
from importlib import metadata
from pathlib import Path

#: pyproject.toml of the source tree this package sits in (used only when lietraj is not installed).
PYPROJECT = Path(__file__).resolve().parent.parent / "pyproject.toml"

#: What :func:`package_version` says when neither the metadata nor a pyproject.toml gives a version (PEP 440).
NO_VERSION = "0+unknown"


def package_version(pyproject: Path = PYPROJECT) -> str:
    """The installed distribution's version, else ``pyproject``'s ``[project] version``, else :data:`NO_VERSION`."""
    try:
        return metadata.version("lietraj")
    except metadata.PackageNotFoundError:
        pass
    try:
        return str(tomllib.loads(pyproject.read_text())["project"]["version"])
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        return NO_VERSION


__version__ = package_version()
