"""The console command as a process: what a shell sees."""

from __future__ import annotations

import os
import subprocess
import sys


def test_a_reader_that_leaves_early_ends_the_command_quietly_with_sigpipe_s_status():
    read_end, write_end = os.pipe()
    os.close(read_end)  # `stereonav scenes | head -0`: the reader is gone before the first line
    try:
        done = subprocess.run([sys.executable, "-m", "stereonav.cli.main", "scenes"], stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert done.returncode == 141
    assert "Traceback" not in done.stderr and "BrokenPipeError" not in done.stderr
