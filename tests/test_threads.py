"""The malloc arena cap of an FE run (wrinkletk.threads.cap_malloc_arenas): each case runs in a fresh
interpreter, because the cap holds for the rest of a process."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="mallopt(M_ARENA_MAX) is glibc's")

# Four Python threads each allocate 64 kB numpy arrays (below the mmap threshold: from an arena), then
# glibc's malloc_info(3) lists the heaps (arenas) of the process: one <heap nr=...> element each.
PROBE = r"""
import ctypes, json, sys, tempfile, threading
import numpy as np
from wrinkletk.threads import cap_malloc_arenas

capped = cap_malloc_arenas() if sys.argv[1] == "cap" else None
keep = []
def work():
    keep.extend(np.ones(8192) for _ in range(16))
threads = [threading.Thread(target=work) for _ in range(4)]
[t.start() for t in threads]
[t.join() for t in threads]
libc = ctypes.CDLL(None)
libc.fopen.restype = ctypes.c_void_p
with tempfile.NamedTemporaryFile("r", suffix=".xml") as f:
    fp = libc.fopen(f.name.encode(), b"w")
    libc.malloc_info(0, ctypes.c_void_p(fp))
    libc.fclose(ctypes.c_void_p(fp))
    heaps = f.read().count("<heap nr=")
print(json.dumps({"capped": capped, "heaps": heaps}))
"""


def probe(mode: str, **env) -> dict:
    e = {k: v for k, v in os.environ.items() if k != "MALLOC_ARENA_MAX"}
    e.update(env)
    out = subprocess.run([sys.executable, "-c", PROBE, mode], env=e, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_without_the_cap_threads_get_arenas_of_their_own():
    # the premise of the cap: glibc's default gives the allocating threads extra arenas
    assert probe("none")["heaps"] >= 2


def test_the_cap_keeps_every_thread_on_one_arena():
    r = probe("cap")
    assert r["capped"] is True
    assert r["heaps"] == 1


def test_a_malloc_arena_max_of_the_environment_is_left_alone():
    r = probe("cap", MALLOC_ARENA_MAX="3")
    assert r["capped"] is False
    assert r["heaps"] >= 2  # the user's 3 arenas, not the cap's one
