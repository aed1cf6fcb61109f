"""The package's surface: lietraj.__version__ from pyproject's version, lietraj.verify as module and function."""

from __future__ import annotations

import inspect
import tomllib
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

import lietraj
import lietraj._version
import lietraj.verify as verify_module

PYPROJECT = Path(__file__).resolve().parent.parent / "pyproject.toml"


def test_version_is_pyprojects():
    assert lietraj.__version__ == tomllib.loads(PYPROJECT.read_text())["project"]["version"]
    assert lietraj.__version__ == metadata.version("lietraj")


def test_version_without_the_metadata_reads_pyproject_then_gives_up(monkeypatch, tmp_path):
    def not_installed(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(lietraj._version.metadata, "version", not_installed)
    assert lietraj._version.package_version(PYPROJECT) == lietraj.__version__
    (tmp_path / "pyproject.toml").write_text('[project]\nname = "lietraj"\nversion = "9.8.7"\n')
    assert lietraj._version.package_version(tmp_path / "pyproject.toml") == "9.8.7"
    assert lietraj._version.package_version(tmp_path / "missing.toml") == lietraj._version.NO_VERSION


def test_lietraj_verify_is_the_module_and_its_function(go2_hop):
    """`lietraj.verify.TOLERANCES` as the docs write it, and `lietraj.verify(result)` as user code calls it."""
    from lietraj import verify

    assert lietraj.verify is verify_module is verify
    assert lietraj.verify.TOLERANCES["slip"] == 1e-4 and callable(lietraj.verify.task_outcome)
    assert lietraj.verify(go2_hop) == lietraj.verify.verify(go2_hop) == go2_hop.verify


def test_citation_file_names_this_version_and_the_paper():
    yaml = pytest.importorskip("yaml")
    citation = yaml.safe_load((PYPROJECT.parent / "CITATION.cff").read_text())
    assert citation["cff-version"] == "1.2.0" and citation["type"] == "software"
    assert citation["version"] == lietraj.__version__
    assert citation["license"] == tomllib.loads(PYPROJECT.read_text())["project"]["license"]
    (paper,) = citation["references"]
    assert paper["title"].startswith("A Comparative Study of Floating-Base Space Parameterizations")
    assert [author["family-names"] for author in paper["authors"]] == ["Tsiatsianas", "Kiourt", "Chatzilygeroudis"]


def test_lietraj_verify_shows_the_verifiers_parameters():
    """An IDE and help() read the call's signature: the verifier's, not the module wrapper's (*args, **kwargs)."""
    assert list(inspect.signature(lietraj.verify).parameters) == list(inspect.signature(lietraj.verify.verify).parameters)
    assert "result" in inspect.signature(lietraj.verify).parameters


def test_solve_takes_a_result_as_its_warm_start_as_run_task_does(go2_hop):
    """A solved trajectory given to solve() is its starting point (the iterate before any step is that solution),
    and a solve from it converges in fewer iterations than from the default guess."""
    from conftest import go2_hop_problem

    start = lietraj.solve(go2_hop_problem(), warm_start=go2_hop, verify=False, max_iter=0)
    np.testing.assert_allclose(start.q, go2_hop.q, atol=1e-12)
    again = lietraj.solve(go2_hop_problem(), warm_start=go2_hop, verify=False)
    assert again.converged and again.iterations < go2_hop.iterations
