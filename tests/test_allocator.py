"""The command line's choice of memory allocator (stereonav.cli.allocator)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from stereonav.cli.allocator import ALLOCATOR_ENV, JEMALLOC_CONF, find_jemalloc, jemalloc_environ

LIB = "/usr/lib/x86_64-linux-gnu/libjemalloc.so.2"


def test_jemalloc_is_preloaded_with_the_keep_freed_pages_settings():
    env = jemalloc_environ({"PATH": "/bin"}, lambda: LIB, platform="linux")
    assert env == {"PATH": "/bin", "LD_PRELOAD": LIB, "MALLOC_CONF": JEMALLOC_CONF}


def test_a_user_s_preload_and_jemalloc_settings_are_kept():
    env = jemalloc_environ({"LD_PRELOAD": "/opt/libfoo.so", "MALLOC_CONF": "narenas:1"}, lambda: LIB, platform="linux")
    assert env["LD_PRELOAD"] == f"{LIB}:/opt/libfoo.so"
    assert env["MALLOC_CONF"] == "narenas:1"


@pytest.mark.parametrize("environ, library, platform", [
    ({ALLOCATOR_ENV: "system"}, LIB, "linux"),       # the user's choice
    ({}, None, "linux"),                             # not installed
    ({}, LIB, "darwin"),                             # LD_PRELOAD is Linux's
    ({"LD_PRELOAD": LIB}, LIB, "linux"),             # the re-executed process: once only
    ({"LD_PRELOAD": "/elsewhere/libjemalloc.so"}, LIB, "linux"),
])
def test_no_re_execution_where_it_is_not_wanted_or_already_done(environ, library, platform):
    looked_up = []
    assert jemalloc_environ(environ, lambda: looked_up.append(1) or library, platform=platform) is None
    assert looked_up == ([1] if library is None else [])  # the lookup only where nothing else said no


def test_an_unknown_allocator_choice_is_named():
    with pytest.raises(ValueError, match="STEREONAV_ALLOCATOR='tcmalloc'"):
        jemalloc_environ({ALLOCATOR_ENV: "tcmalloc"}, lambda: LIB, platform="linux")


@pytest.mark.skipif(not sys.platform.startswith("linux") or find_jemalloc() is None,
                    reason="jemalloc is not installed (scripts/setup.sh installs it on Debian/Ubuntu)")
@pytest.mark.parametrize("choice, expected", [("jemalloc", "jemalloc"), ("system", "system")])
def test_the_process_re_executes_itself_under_jemalloc_unless_told_not_to(choice, expected):
    code = ("import sys; from stereonav.cli.allocator import reexec_under_jemalloc, active_allocator; "
            "reexec_under_jemalloc(); print(active_allocator(), sys.argv[1:])")
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "MALLOC_CONF")}
    env[ALLOCATOR_ENV] = choice
    out = subprocess.run([sys.executable, "-c", code, "an argument"], env=env, capture_output=True, text=True,
                         timeout=60, check=True).stdout
    assert out.strip() == f"{expected} ['an argument']"
