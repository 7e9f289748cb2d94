"""The temporary name every output is written to before it is renamed into place (it imports
nothing of cempack but its errors, so that any module can use it)."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import CempackError


def atomic_path(path: str | Path) -> Path:
    """A temporary name beside ``path`` to write to before renaming it into place
    (``os.replace``), so that a reader never sees a half-written file.

    Parameters
    ----------
    path : str or Path
        The final file.

    Returns
    -------
    Path
    """
    p = Path(path)
    if p.is_dir():
        raise CempackError(f"{str(p)!r} is a folder; give the name of a file to write")
    return p.with_name(f".{p.name}.{os.getpid()}.tmp{p.suffix}")


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (a temporary file, then a rename); its folder is
    created. On a full disk (any OSError) the temporary file is removed and the error names
    the file, in one sentence.

    Parameters
    ----------
    path : str or Path
        The file.
    data : bytes
        The content.

    Returns
    -------
    Path
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = atomic_path(p)
    try:
        tmp.write_bytes(data)
        os.replace(tmp, p)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise CempackError(f"{p} could not be written: {exc.strerror or exc}") from None
    return p


#: The file of an output folder that lists every other file with its SHA-256, written last.
MANIFEST = "manifest.json"


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where the
    system cannot."""
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    rc = renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (38, 22, 95):  # ENOSYS, EINVAL (file system without it), EOPNOTSUPP
        return False
    raise OSError(err, os.strerror(err), str(b))


def _running(pid: int) -> bool:
    """Whether a process ``pid`` exists (one of another user counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def file_sha256(path: Path) -> str:
    """SHA-256 of a file, read in blocks."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(2**20), b""):
            h.update(block)
    return h.hexdigest()


class OutputFolder:
    """An output folder written as one unit: everything goes into a staging folder beside
    it, a manifest (:data:`MANIFEST`) listing every file with its SHA-256 is written last, and
    the staging folder is then swapped in whole. Until that swap the old result stays as it
    was; after it the new one is complete. A reader checks the manifest
    (:func:`check_manifest`), so a folder changed by hand or left half-copied is refused.

    The swap is one atomic exchange where the system has one (Linux ``renameat2``); elsewhere
    it is two renames, and a kill between them leaves the old result under
    ``.NAME.old-PID`` and no folder ``NAME``.

    Use as a context manager: ``with OutputFolder(out) as d: ...write into d...``; an error
    inside leaves the old result and removes the staging folder.

    Parameters
    ----------
    path : str or Path
        The output folder.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.staging = self.path.with_name(f".{self.path.name}.staging-{os.getpid()}")

    def __enter__(self) -> Path:
        import shutil

        if self.path.exists() and not self.path.is_dir():
            raise CempackError(f"{str(self.path)!r} is a file; give a folder for the outputs")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for stale in self.path.parent.glob(f".{self.path.name}.staging-*"):
            pid = stale.name.rsplit("-", 1)[-1]
            if stale == self.staging or not (pid.isdigit() and _running(int(pid))):
                shutil.rmtree(stale, ignore_errors=True)  # left by a run that was killed
        self.staging.mkdir()
        return self.staging

    def __exit__(self, kind, value, tb) -> None:  # noqa: ANN001 - the context protocol
        import shutil

        if kind is None:
            try:
                self.commit()
            except OSError as exc:
                kind, value = type(exc), exc
        if kind is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            if issubclass(kind, OSError):  # a full disk: the folder named, in one sentence
                why = getattr(value, "strerror", None) or str(value)
                raise CempackError(f"{self.path} could not be written: {why}") from None
            if issubclass(kind, CempackError) and str(self.staging) in str(value):
                # a file of the unit named where it was to be, not in the staging folder
                msg = str(value).replace(str(self.staging), str(self.path))
                raise CempackError(msg) from None

    def commit(self) -> None:
        """Write the manifest and swap the staging folder in."""
        import shutil

        files = sorted(
            str(p.relative_to(self.staging))
            for p in self.staging.rglob("*")
            if p.is_file() and p.name != MANIFEST
        )
        digests = {f: file_sha256(self.staging / f) for f in files}
        os.replace(manifest_draft(self.staging, digests), self.staging / MANIFEST)
        if not self.path.exists():
            os.rename(self.staging, self.path)
            return
        if _exchange(self.staging, self.path):
            shutil.rmtree(self.staging, ignore_errors=True)  # it now holds the old result
            return
        old = self.path.with_name(f".{self.path.name}.old-{os.getpid()}")
        os.rename(self.path, old)
        os.rename(self.staging, self.path)
        shutil.rmtree(old, ignore_errors=True)


def manifest_draft(folder: Path, files: dict[str, str]) -> Path:
    """The manifest of ``folder`` listing ``files`` (name -> SHA-256), written to its
    temporary name (:func:`atomic_path`); the caller renames it into place when the files it
    lists are.

    Parameters
    ----------
    folder : Path
        The output folder.
    files : dict of str to str
        Every file of the unit but the manifest, with its SHA-256.

    Returns
    -------
    Path
        The temporary file.
    """
    import json

    tmp = atomic_path(Path(folder) / MANIFEST)
    tmp.write_text(json.dumps({"files": files}, indent=1, sort_keys=True), encoding="utf-8")
    return tmp


def check_manifest(folder: str | Path) -> dict[str, str]:
    """The manifest of an output folder, checked: every file it lists is there with the
    SHA-256 it lists. A folder without one is accepted as it is (written by an older
    cempack); one whose files differ is refused in one sentence.

    Parameters
    ----------
    folder : str or Path
        An output folder (:class:`OutputFolder`).

    Returns
    -------
    dict
        File -> SHA-256 ({} without a manifest).
    """
    import json

    d = Path(folder)
    m = d / MANIFEST
    if not m.is_file():
        return {}
    try:
        files = json.loads(m.read_text(encoding="utf-8"))["files"]
        assert isinstance(files, dict)
    except (ValueError, KeyError, TypeError, AssertionError):
        raise CempackError(f"{m}: not a readable manifest") from None
    for name, digest in files.items():
        p = (d / name).resolve()
        if d.resolve() not in p.parents:
            raise CempackError(f"{m}: names {name!r}, outside the folder")
        if not p.is_file():
            raise CempackError(f"{d}: {name} is missing (the manifest lists it)")
        if file_sha256(p) != digest:
            raise CempackError(
                f"{d}: {name} is not the file the manifest lists (changed after it was written)"
            )
    return files


def file_stem(name: str) -> str:
    """The file stem of a material or mix name: letters folded to ASCII, every run of other
    characters one ``_``, lower case (``CEM II/A-LL 42.5 R`` -> ``cem_ii_a_ll_42_5_r``).

    The same for the CLI and the app, and a fixed point (a stem is its own stem), so that a
    file named from a name is found again from that name.

    Parameters
    ----------
    name : str
        A material or mix name.

    Returns
    -------
    str

    Examples
    --------
    >>> file_stem("CEM II/A-LL 42.5 R"), file_stem("No. 2 filler"), file_stem("  ")
    ('cem_ii_a_ll_42_5_r', 'no_2_filler', 'unnamed')
    """
    import re
    import unicodedata

    folded = unicodedata.normalize("NFKD", str(name)).encode("ascii", "ignore").decode("ascii")
    stem = re.sub(r"[^a-z0-9]+", "_", folded.lower()).strip("_")
    return stem[:80].rstrip("_") or "unnamed"
