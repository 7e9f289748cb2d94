"""The CPU meter that keeps a placement off the CPUs other processes keep busy
(:class:`cempack.limits.CpuMeter`)."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cempack.limits import BUSY_FIELDS, CpuMeter, proc_stat_busy

FIELDS = st.lists(st.integers(0, 10**12), min_size=4, max_size=10)


@settings(max_examples=200, deadline=None)
@given(st.lists(FIELDS, min_size=1, max_size=8), st.data())
def test_proc_stat_busy_sums_the_busy_fields_of_the_chosen_cpus(cpus, data):
    chosen = data.draw(st.sets(st.integers(0, len(cpus) - 1), min_size=1))
    total = [sum(f) for f in zip(*[c + [0] * (10 - len(c)) for c in cpus], strict=True)]
    text = "cpu  " + " ".join(map(str, total)) + "\n"
    text += "".join(f"cpu{k} " + " ".join(map(str, c)) + "\n" for k, c in enumerate(cpus))
    text += "intr 1 2 3\nctxt 99\n"
    want = sum(cpus[k][i] for k in chosen for i in BUSY_FIELDS if i < len(cpus[k]))
    assert proc_stat_busy(text, chosen) == float(want)


@settings(max_examples=100, deadline=None)
@given(st.text(alphabet="abcxyz ", min_size=1, max_size=6).filter(lambda s: s.strip()))
def test_proc_stat_busy_names_an_unreadable_line(junk):
    with pytest.raises(ValueError, match="unreadable /proc/stat line 'cpu0"):
        proc_stat_busy(f"cpu0 1 2 {junk} 4\n", {0})
    with pytest.raises(ValueError, match=r"no cpuN line for CPUs \[3\]"):
        proc_stat_busy("cpu0 1 2 3 4\n", {3})


def test_free_cpus_leaves_the_busy_ones_rounded_and_at_least_one(monkeypatch):
    """others = (busy CPU seconds - this process's CPU seconds) / wall seconds."""
    import cempack.limits

    monkeypatch.setattr(cempack.limits, "available_cpus", lambda: 2)
    readings = iter(
        [
            (0.0, 0.0, 0.0),
            (1.0, 2.0, 1.0),  # 1 CPU of others: one thread left
            (2.0, 3.5, 2.0),  # 0.5 of others: rounds to none busy
            (3.0, 5.0, 2.0),  # 2 of others: still one thread
            None,  # unreadable: as many as wanted
        ]
    )
    monkeypatch.setattr(CpuMeter, "_reading", lambda self: next(readings))
    m = CpuMeter()
    assert [m.free_cpus(2) for _ in range(4)] == [1, 2, 1, 2]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/stat")
def test_meter_sees_a_process_that_keeps_a_cpu_busy():
    """A real competing process (a busy loop) is seen as about one CPU of others; this
    process sleeping meanwhile counts for nothing."""
    m = CpuMeter()
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)
        m.others()
        time.sleep(1.0)
        others = m.others()
    finally:
        burner.kill()
        burner.wait()
    assert others is not None and others >= 0.5
