"""scripts/setup.sh and .ci/run: the README's commands on a distribution python (PEP 668).

The real install is what CI runs (.ci/run, minutes and gigabytes); here a stub interpreter stands
in for python so that what the script does with it can be checked in a second.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# A stand-in python: logs every call; `-m venv DIR` makes DIR/bin/python, a copy of itself.
STUB = r"""#!/usr/bin/env bash
echo "$0 $*" >> "$STUB_LOG"
if [ "$1" = "-m" ] && [ "$2" = "venv" ]; then
  mkdir -p "$3/bin" && cp "$0" "$3/bin/python" && chmod +x "$3/bin/python"; exit 0
fi
if [ "$1" = "-m" ] && [ "$2" = "pip" ]; then
  if [ -n "$STUB_PIP_FAILS" ]; then
    echo "error: externally-managed-environment (stub pip)" >&2; exit 1
  fi
  exit 0
fi
if [ "$1" = "-c" ]; then
  case "$2" in *sys.executable*) echo "$0";; *import\ stereonav*) echo "[setup] ok: stub";; esac
  exit 0
fi
exit 0
"""

pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


def _run_setup(tmp_path: Path, pip_fails: bool) -> tuple[subprocess.CompletedProcess, list[str], Path]:
    stub = tmp_path / "python3"
    stub.write_text(STUB)
    stub.chmod(0o755)
    log = tmp_path / "calls.log"
    venv = tmp_path / "venv"
    env = dict(os.environ, PYTHON=str(stub), STEREONAV_VENV=str(venv), STUB_LOG=str(log),
               STUB_PIP_FAILS="1" if pip_fails else "")
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "setup.sh")], env=env, capture_output=True, text=True,
                          timeout=60)
    calls = log.read_text().splitlines() if log.exists() else []
    return proc, calls, venv


def test_setup_installs_into_a_venv_not_the_base_python(tmp_path):
    proc, calls, venv = _run_setup(tmp_path, pip_fails=False)
    assert proc.returncode == 0, proc.stderr
    assert any(c.endswith(f"-m venv {venv}") for c in calls), calls
    pip_calls = [c for c in calls if " -m pip install" in c]
    assert pip_calls and all(c.startswith(str(venv / "bin" / "python")) for c in pip_calls), calls
    checks = [c for c in calls if "import stereonav" in c]
    assert checks and all(c.startswith(str(venv / "bin" / "python")) for c in checks), calls


def test_a_failing_pip_fails_the_setup_with_pips_message(tmp_path):
    proc, calls, _ = _run_setup(tmp_path, pip_fails=True)
    assert proc.returncode != 0
    assert "externally-managed-environment (stub pip)" in proc.stderr
    # it stops at pip: no import check afterwards, no "ok"
    assert not any("import stereonav" in c for c in calls), calls
    assert "[setup] ok" not in proc.stdout


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return [line.strip() for block in re.findall(r"```bash\n(.*?)```", quick, re.S) for line in block.splitlines()
            if line.strip()]


def test_readme_commands_run_through_the_venv_and_ci_runs_them_as_written():
    commands = _readme_commands()
    assert len(commands) == 2, commands
    for cmd in commands:
        setup, _, rest = cmd.partition(" && ")
        assert setup == "bash scripts/setup.sh"
        assert rest.startswith(".venv/bin/"), f"{cmd!r}: the README's command must run through the setup's venv"
    ci = (ROOT / ".ci" / "run").read_text()
    test_cmd = next(c for c in commands if "pytest" in c)
    assert test_cmd in ci, "CI must run the README's test command as written"
    # CI takes the distribution's python3, not an interpreter prepared beforehand
    assert "/usr/bin/python3" in ci and "EXTERNALLY-MANAGED" in ci
