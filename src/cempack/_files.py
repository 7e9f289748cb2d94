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
