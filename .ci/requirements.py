"""pyproject's requirements (test and dask extras included): their bare names, or the installed versions."""

import re
import sys
import tomllib
from importlib.metadata import version
from pathlib import Path

project = tomllib.loads((Path(__file__).parent.parent / "pyproject.toml").read_text())["project"]
requirements = project["dependencies"] + [r for extra in project["optional-dependencies"].values() for r in extra]
names = sorted({re.match(r"[A-Za-z0-9_.-]+", r).group(0) for r in requirements})
if sys.argv[1:] == ["--names"]:
    print(" ".join(names))
elif sys.argv[1:] == ["--versions"]:
    print("\n".join(f"  {name} {version(name)}" for name in names))
else:
    sys.exit("usage: requirements.py --names | --versions")
