"""Guards against input that would exhaust the machine, checked before the work starts.

* Files read as input (configs, PSD exports, tables, summaries) must be regular files of at
  most :data:`MAX_INPUT_BYTES`; ``/dev/zero`` or a stray multi-gigabyte file is refused with
  a sentence instead of growing without bound.
* Large allocations are estimated first and refused above a memory budget
  (:func:`memory_budget`: ``CEMPACK_MAX_MEMORY_GB`` or an explicit value, else 80 % of the
  memory available now), with the estimate in the message.
* Threads are not taken from CPUs that other processes keep busy (:class:`CpuMeter`): a
  placement sharing two cores with another job runs on one thread instead of spinning at
  every join while the other job holds the second core.
* Output folders are checked before any work (:func:`check_output_dir`), so that a folder
  that is a file, lies under a file or cannot be written is reported at once, not after an
  hour of packing.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

from ._docs import shared
from ._files import atomic_path
from .errors import CempackError

__all__ = [
    "MAX_INPUT_BYTES",
    "read_input_bytes",
    "read_input_text",
    "available_memory",
    "memory_budget",
    "check_memory",
    "check_output_dir",
    "available_cpus",
    "CpuMeter",
    "proc_stat_busy",
]

#: Largest input file read (bytes): configs, PSD exports and tables are kilobytes.
MAX_INPUT_BYTES = 64 * 2**20
#: Largest PSD file or instrument export read (bytes; the web app's uploads alike): an export
#: of a few hundred channels is a few kB, a long sieve record some tens of kB, so 10 MiB
#: (some 500,000 rows) is none of these, and it is refused at once instead of parsed for a
#: minute.
MAX_PSD_BYTES = 10 * 2**20
#: Share of the available memory a computation may plan to use by default.
MEMORY_SHARE = 0.8


@shared
def read_input_bytes(
    path: str | Path, what: str = "input file", limit: int = MAX_INPUT_BYTES
) -> bytes:
    """The bytes of a regular input file of at most ``limit`` bytes.

    Parameters
    ----------
    %(input_file)s
    limit : int
        The most bytes it may have (default :data:`MAX_INPUT_BYTES`).

    Returns
    -------
    bytes
    """
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise CempackError(f"no such file: {str(p)!r}") from None
    except OSError as exc:
        raise CempackError(f"cannot read {str(p)!r}: {exc.strerror}") from None
    import stat

    if not stat.S_ISREG(st.st_mode):
        raise CempackError(f"{str(p)!r} is not a regular file (a {what} is expected)")
    if st.st_size > limit:
        raise CempackError(
            f"{str(p)!r} is {st.st_size / 2**20:.0f} MiB, larger than any {what} "
            f"({limit // 2**20} MiB at most)"
        )
    try:
        with p.open("rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise CempackError(f"cannot read {str(p)!r}: {exc.strerror}") from None
    if len(data) > limit:
        raise CempackError(f"{str(p)!r} grew beyond {limit // 2**20} MiB while read")
    return data


@shared
def read_input_text(path: str | Path, what: str = "input file", encoding: str = "utf-8-sig") -> str:
    """The text of a regular input file (:func:`read_input_bytes`), decoded strictly.

    Parameters
    ----------
    %(input_file)s
    encoding : str
        Its encoding (default UTF-8, with or without a byte-order mark).

    Returns
    -------
    str
    """
    data = read_input_bytes(path, what)
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise CempackError(
            f"{str(path)!r} is not a text ({encoding.upper()}) {what}: byte "
            f"0x{data[exc.start]:02X} at offset {exc.start}"
        ) from None


def available_memory() -> int:
    """Bytes of memory available to this process now (Linux ``MemAvailable``, else the
    physical free pages; 0 if unknown)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 0


def memory_budget(max_memory_gb: float | None = None) -> int:
    """Bytes a computation may plan to use.

    Parameters
    ----------
    max_memory_gb : float, optional
        The budget in GB (1e9 bytes). Default: the environment variable
        ``CEMPACK_MAX_MEMORY_GB``, else 80 % of :func:`available_memory` (no limit if that is
        unknown).

    Returns
    -------
    int
    """
    source = "max_memory_gb"
    if max_memory_gb is None and os.environ.get("CEMPACK_MAX_MEMORY_GB"):
        max_memory_gb, source = os.environ["CEMPACK_MAX_MEMORY_GB"], "CEMPACK_MAX_MEMORY_GB"
    if max_memory_gb is not None:
        try:
            gb = float(max_memory_gb)
        except (TypeError, ValueError):
            gb = math.nan
        if isinstance(max_memory_gb, bool) or not (math.isfinite(gb) and gb > 0):
            raise CempackError(f"{source} must be a positive number of GB, got {max_memory_gb!r}")
        return int(gb * 1e9)
    avail = available_memory()
    return int(MEMORY_SHARE * avail) if avail > 0 else 2**62


def check_memory(estimate: float, what: str, max_memory_gb: float | None = None) -> None:
    """Refuse a computation whose estimated memory exceeds the budget.

    Parameters
    ----------
    estimate : float
        Estimated peak bytes.
    what : str
        The computation, with its size (e.g. ``"packing 2,000,000 particles"``).
    max_memory_gb : float, optional
        Budget (:func:`memory_budget`).
    """
    budget = memory_budget(max_memory_gb)
    if estimate > budget:
        raise CempackError(
            f"{what} needs about {estimate / 1e9:.3g} GB of memory, more than the "
            f"{budget / 1e9:.3g} GB allowed (set --max-memory or CEMPACK_MAX_MEMORY_GB to "
            "allow more, or make the box smaller or d_min larger)"
        )


def check_output_dir(path: str | Path) -> Path:
    """Make sure ``path`` is (or can be made) a writable folder, before any work.

    Writes and removes a probe file in it (folders made for the probe are removed again, so a
    run refused later leaves nothing); a path that is a file, lies under a file, has a name
    too long for the file system or cannot be written is a :class:`CempackError`.

    Parameters
    ----------
    path : str or Path
        The output folder.

    Returns
    -------
    Path
    """
    p = Path(path)
    try:
        if p.exists() and not p.is_dir():
            raise CempackError(f"output folder {str(p)!r} is a file, not a folder")
        for parent in p.parents:
            if parent.exists() and not parent.is_dir():
                raise CempackError(f"output folder {str(p)!r} lies under {str(parent)!r}, a file")
        made = [d for d in (p, *p.parents) if not d.exists()]
        p.mkdir(parents=True, exist_ok=True)
        probe = atomic_path(p / ".cempack-write-test")
        probe.write_bytes(b"")
        probe.unlink()
        for d in made:  # nothing is left behind by a check (the output is made at the end)
            d.rmdir()
    except OSError as exc:
        raise CempackError(
            f"cannot write to the output folder {str(p)!r}: {exc.strerror or exc}"
        ) from None
    return p


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the system has one, so a
    container or ``taskset`` limit is seen), else ``os.cpu_count()``.

    Returns
    -------
    int
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


#: The kernel's cumulative CPU times (Linux): lines ``cpuN user nice system idle iowait irq
#: softirq steal ...`` in clock ticks (``SC_CLK_TCK`` per second).
PROC_STAT = "/proc/stat"
#: Fields of a ``cpuN`` line counted as busy: user, nice, system, irq, softirq, steal (guest
#: time is already inside user; idle and iowait are free).
BUSY_FIELDS = (0, 1, 2, 5, 6, 7)


def proc_stat_busy(text: str, cpus: set[int] | None = None) -> float:
    """Busy clock ticks summed over the ``cpuN`` lines of a ``/proc/stat`` text.

    Parameters
    ----------
    text : str
        Contents of ``/proc/stat``.
    cpus : set of int, optional
        Only these CPUs (all if None).

    Returns
    -------
    float
        Ticks spent in user, nice, system, irq, softirq and steal (:data:`BUSY_FIELDS`).

    Raises
    ------
    ValueError
        When no ``cpuN`` line of the selection can be read.

    Examples
    --------
    >>> proc_stat_busy("cpu  9 0 9 9\\ncpu0 4 1 2 100 7 1 1 0\\ncpu1 5 0 0 90\\n", {0})
    9.0
    """
    busy, seen = 0.0, 0
    for line in text.splitlines():
        name, _, rest = line.partition(" ")
        if not (name.startswith("cpu") and name[3:].isdigit()):
            continue
        if cpus is not None and int(name[3:]) not in cpus:
            continue
        vals = rest.split()
        try:
            busy += sum(float(vals[k]) for k in BUSY_FIELDS if k < len(vals))
        except ValueError:
            raise ValueError(f"unreadable {PROC_STAT} line {line!r}") from None
        seen += 1
    if not seen:
        raise ValueError(f"no cpuN line for CPUs {sorted(cpus or [])} in {PROC_STAT}")
    return busy


class CpuMeter:
    """How many of this process's CPUs other processes kept busy since the last reading.

    The busy time of the CPUs in the affinity mask (``/proc/stat``) minus this process's
    own CPU time (:func:`os.times`, all its threads), over the wall time between readings.
    On a system without ``/proc/stat`` :meth:`others` returns None and nothing adapts.

    Examples
    --------
    >>> m = CpuMeter()
    >>> x = m.others()
    >>> x is None or x >= 0.0
    True
    """

    def __init__(self) -> None:
        try:
            self._cpus: set[int] | None = set(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            self._cpus = None
        self._tick = float(os.sysconf("SC_CLK_TCK")) if hasattr(os, "sysconf") else 100.0
        self._last = self._reading()

    def _reading(self) -> tuple[float, float, float] | None:
        try:
            with open(PROC_STAT, encoding="ascii") as fh:
                busy = proc_stat_busy(fh.read(), self._cpus) / self._tick
        except (OSError, ValueError):
            return None
        own = os.times()
        return time.monotonic(), busy, own.user + own.system

    def others(self) -> float | None:
        """CPUs other processes kept busy on average since the last reading (or since the
        meter was made).

        Returns
        -------
        float or None
            At least 0; None where it cannot be measured.
        """
        now = self._reading()
        last, self._last = self._last, now
        if now is None or last is None or now[0] <= last[0]:
            return None
        return max(0.0, ((now[1] - last[1]) - (now[2] - last[2])) / (now[0] - last[0]))

    def free_cpus(self, n: int) -> int:
        """Threads to run out of ``n`` wanted: the CPUs available less those others kept
        busy since the last reading (rounded), at most ``n``, at least one.

        Parameters
        ----------
        n : int
            Threads wanted.

        Returns
        -------
        int
            ``n`` where nothing can be measured.
        """
        others = self.others()
        if others is None:
            return n
        return max(1, min(n, int(math.floor(available_cpus() - others + 0.5))))
