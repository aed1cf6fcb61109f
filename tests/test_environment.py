"""The environment a run records: the CPU, the BLAS, the thread settings and the library versions."""

from __future__ import annotations

import json

import cyipopt
import numpy as np
import pinocchio

from lietraj.environment import THREAD_VARIABLES, describe, environment


def test_environment_names_the_machine_and_the_versions_that_decide_a_path():
    env = environment()
    json.dumps(env)  # JSON-ready, as summary.json and the store keep it
    assert env["numpy"] == np.__version__ and env["pinocchio"] == pinocchio.__version__
    assert env["ipopt"] == ".".join(map(str, cyipopt.IPOPT_VERSION))  # the banner's version is the library's
    assert env["linear_solver"].startswith("MUMPS ") and env["linear_solver"] != "MUMPS "
    assert env["cores"] >= 1 and env["cpu"] and set(env["thread_variables"]) == set(THREAD_VARIABLES)
    line = describe(env)
    assert env["cpu"] in line and env["blas"] in line and env["linear_solver"] in line


def test_a_summary_records_the_environment(go2_hop):
    from lietraj.run import summary

    assert summary(go2_hop)["environment"] == environment()
