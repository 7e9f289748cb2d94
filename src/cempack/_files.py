"""The temporary name every output is written to before it is renamed into place (no
imports of cempack, so that any module can use it)."""

from __future__ import annotations

import os
from pathlib import Path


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
    return p.with_name(f".{p.name}.{os.getpid()}.tmp{p.suffix}")
