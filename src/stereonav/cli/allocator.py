"""Run the command line under jemalloc where the machine has it (docs/training.md, "The memory allocator").

glibc's malloc serves every block above its mmap ceiling (32 MiB on 64-bit Linux, however
``M_MMAP_THRESHOLD`` is set) with a fresh ``mmap`` and gives it back on ``free``. The SNN's 64³
decoder activations are larger than that, so every training step asks the kernel again for memory
it has just returned, and the kernel faults in and zeroes each page: on this project's 2-core VMs a
perception training process took ~70,000 page faults a second and spent ~15 % of its CPU time in
the kernel. jemalloc, told to keep what is freed (no decay of freed pages, no separate arena for
huge blocks: ``JEMALLOC_CONF``), hands the same pages out again.

The allocator can only be chosen before the process starts (``LD_PRELOAD``), so the command line
re-executes itself once, under jemalloc, when it finds the library and the user has not chosen
(``STEREONAV_ALLOCATOR=system`` keeps glibc's). Numbers do not change with the allocator, only speed.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from collections.abc import Callable, Mapping

ALLOCATOR_ENV = "STEREONAV_ALLOCATOR"
"""``jemalloc`` (the default, where installed) or ``system``."""
JEMALLOC_CONF = "oversize_threshold:0,dirty_decay_ms:-1,muzzy_decay_ms:-1"
"""Keep freed pages for reuse: never decay them, and no eagerly purged arena for blocks above 8 MiB."""
_LIBRARY_PATHS = (
    "/usr/lib/x86_64-linux-gnu/libjemalloc.so.2",  # Debian / Ubuntu: apt package libjemalloc2
    "/usr/lib/aarch64-linux-gnu/libjemalloc.so.2",
    "/usr/lib64/libjemalloc.so.2",
    "/usr/lib/libjemalloc.so.2",
    "/usr/local/lib/libjemalloc.so.2",
)


def find_jemalloc() -> str | None:
    """The path (or the loader's name) of an installed jemalloc, or None."""
    for path in _LIBRARY_PATHS:
        if os.path.isfile(path):
            return path
    return ctypes.util.find_library("jemalloc")


def jemalloc_environ(environ: Mapping[str, str], find: Callable[[], str | None] = find_jemalloc,
                     platform: str = sys.platform) -> dict | None:
    """The environment to re-execute under jemalloc, or None where the process should go on as it is:
    not Linux, the user chose (``STEREONAV_ALLOCATOR``), jemalloc is preloaded already (which also
    ends the re-execution after one step, even where the loader could not preload it), or ``find``
    finds no library. ``find`` runs last: its fallback may start ``ldconfig``, which every command's
    start need not pay."""
    choice = environ.get(ALLOCATOR_ENV, "jemalloc")
    if choice not in ("jemalloc", "system"):
        raise ValueError(f"{ALLOCATOR_ENV}={choice!r}: expected 'jemalloc' or 'system'")
    preloaded = environ.get("LD_PRELOAD", "")
    if choice == "system" or not platform.startswith("linux") or "jemalloc" in preloaded:
        return None
    library = find()
    if library is None:
        return None
    env = dict(environ)
    env["LD_PRELOAD"] = f"{library}:{preloaded}" if preloaded else library
    env.setdefault("MALLOC_CONF", JEMALLOC_CONF)  # a user's own jemalloc settings win
    return env


def reexec_under_jemalloc() -> None:
    """Replace this process by the same command under jemalloc, when ``jemalloc_environ`` says so.
    Called before anything heavy is imported: nothing is lost but the interpreter's start."""
    try:
        env = jemalloc_environ(os.environ)
    except ValueError as exc:
        print(f"stereonav: {exc}; going on with the system allocator", file=sys.stderr)
        return
    if env is None:
        return
    # sys.executable, not orig_argv[0]: a bare "python" would be looked up on PATH again
    argv = [sys.executable, *getattr(sys, "orig_argv", [sys.executable, *sys.argv])[1:]]
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        os.execve(sys.executable, argv, env)
    except OSError:
        return  # the process goes on under the system allocator


def active_allocator() -> str:
    """``jemalloc`` when this process has it mapped, else ``system`` (recorded beside benchmarks)."""
    try:
        with open("/proc/self/maps") as f:
            return "jemalloc" if "libjemalloc" in f.read() else "system"
    except OSError:
        return "system"
