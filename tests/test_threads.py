"""The command line asks OpenMP for a passive wait policy before torch loads (oversubscription on a
busy machine made batch-1 inference several times slower; README, Troubleshooting)."""

from __future__ import annotations

import os
import subprocess
import sys

PROBE = """
import os, sys
from stereonav.cli.main import main
assert "torch" not in sys.modules, "torch loaded before the policy could be set"
main(["scenes", "--json"])
import torch
print("POLICY=" + str(os.environ.get("OMP_WAIT_POLICY")))
"""


def _policy(env_extra: dict) -> str:
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    env.update(env_extra)
    proc = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip().splitlines()[-1]


def test_cli_sets_a_passive_openmp_wait_policy():
    assert _policy({}) == "POLICY=PASSIVE"


def test_a_users_own_policy_is_kept():
    assert _policy({"OMP_WAIT_POLICY": "ACTIVE"}) == "POLICY=ACTIVE"
