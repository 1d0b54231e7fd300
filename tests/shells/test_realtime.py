"""services.common.realtime: the `--realtime` spec, the safe-point collection rule, the memory
lock's permission rule, and what a service applies at start (in a child process, so this test
process keeps its own scheduling and collector)."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys

import pytest

from services.common.realtime import (
    CAP_IPC_LOCK_BIT,
    RealtimeSettings,
    RealtimeSpecError,
    due_generation,
    memlock_permitted,
    parse_realtime,
)
from tests.helpers.procs import REPO, run_blimp


@pytest.mark.parametrize(("spec", "expected"), [
    ("off", RealtimeSettings()),
    ("gc", RealtimeSettings(gc=True)),
    ("gc,mlock", RealtimeSettings(gc=True, mlock=True)),
    ("GC,mlock", RealtimeSettings(gc=True, mlock=True)),
    ("fifo:30", RealtimeSettings(fifo_priority=30)),
    ("gc,fifo:99,cpus:1", RealtimeSettings(gc=True, fifo_priority=99, cpus=(1,))),
    ("cpus:0,1,gc", RealtimeSettings(gc=True, cpus=(0, 1))),
    ("cpus:0-2,5", RealtimeSettings(cpus=(0, 1, 2, 5))),
])
def test_realtime_specs(spec, expected):
    assert parse_realtime(spec) == expected


@pytest.mark.parametrize("spec", ["", "fast", "fifo", "fifo:0", "fifo:100", "fifo:x", "gc:1",
                                  "cpus:", "cpus:a", "cpus:3-1", "mlock,bogus"])
def test_bad_realtime_specs_are_refused_with_a_reason(spec):
    with pytest.raises(RealtimeSpecError) as info:
        parse_realtime(spec)
    assert "\n" not in str(info.value)


def test_off_is_off_and_the_others_are_not():
    assert parse_realtime("off").off
    assert not parse_realtime("gc").off


@pytest.mark.parametrize(("counts", "due"), [
    ((0, 0, 0), None),
    ((700, 9, 9), None),  # at the threshold, not past it (CPython's own rule)
    ((701, 0, 0), 0),
    ((701, 11, 0), 1),
    ((701, 11, 11), 2),
    ((701, 0, 11), 2),
    ((5, 50, 50), None),  # older generations wait for a young collection to be due
])
def test_safe_point_collects_what_cpython_would(counts, due):
    assert due_generation(counts, (700, 10, 10)) == due


def test_memory_lock_only_when_future_allocations_cannot_fail():
    assert memlock_permitted(8 * 1024 * 1024, 0)[0] is False
    assert "LimitMEMLOCK=infinity" in memlock_permitted(65536, 0)[1]
    assert memlock_permitted(resource.RLIM_INFINITY, 0) == (True, "RLIMIT_MEMLOCK unlimited")
    assert memlock_permitted(65536, 1 << CAP_IPC_LOCK_BIT) == (True, "CAP_IPC_LOCK")
    assert memlock_permitted(65536, (1 << CAP_IPC_LOCK_BIT) - 1)[0] is False


_CHILD = """
import gc, json, os, sys
from services.common import realtime as rt
state = rt.prepare(rt.parse_realtime(sys.argv[1]))
rt.started(state)
junk = []
for _ in range(3000):
    a = []; a.append(a)  # cycles: only a collection frees them
before = gc.get_count()[0]
state.safe_point()
print(json.dumps({"counters": state.counters(), "policy": os.sched_getscheduler(0),
                  "threshold": gc.get_threshold(), "young_before": before,
                  "young_after": gc.get_count()[0], "refused": state.refused,
                  "summary": state.summary()}))
"""


def _child(spec: str) -> dict:
    out = subprocess.run([sys.executable, "-c", _CHILD, spec], capture_output=True, text=True,
                         timeout=60, cwd=REPO)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.mark.timeout(90)
def test_gc_is_frozen_and_collected_at_the_safe_point():
    got = _child("gc")
    assert got["counters"]["rt.gc_frozen_objects"] > 1000  # the start-up heap, frozen
    assert got["threshold"][0] >= 50_000  # automatic young collections out of the loop's way
    assert got["young_before"] > 700 and got["young_after"] < got["young_before"]
    assert got["counters"]["rt.gc_safe_point_collections"] == 1
    assert got["policy"] == os.SCHED_OTHER  # no scheduler asked for


@pytest.mark.timeout(90)
def test_off_changes_nothing():
    got = _child("off")
    assert got["counters"]["rt.gc_frozen_objects"] == 0
    assert got["counters"]["rt.gc_safe_point_collections"] == 0
    assert got["threshold"][0] < 50_000


@pytest.mark.timeout(90)
def test_fifo_and_mlock_are_applied_or_refused_with_a_reason():
    got = _child("fifo:5,mlock")
    if got["policy"] == os.SCHED_FIFO:
        assert got["counters"]["rt.fifo_priority"] == 5
        assert "SCHED_FIFO 5" in got["summary"]
    else:  # not permitted here: the reason is said, the process ran on
        assert any("SCHED_FIFO 5" in r for r in got["refused"]), got
    assert got["counters"]["rt.memory_locked"] == 1 or any(
        "mlock" in r or "MEMLOCK" in r for r in got["refused"]), got


def test_a_bad_realtime_flag_is_one_line_before_anything_starts():
    result = run_blimp("controller", "--realtime", "fifo:500", timeout_s=60)
    assert result.returncode == 2
    assert result.stderr.startswith("error: --realtime fifo:500: ")
    assert result.stderr.count("\n") == 1
