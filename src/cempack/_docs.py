"""Parameter descriptions that several public functions share, written once (numpydoc).

A docstring names an entry of :data:`PARAMETERS` with a line ``%(name)s`` in its Parameters
section; :func:`shared` puts the entry there, indented as that line, when the function is
defined. ``help()``, the docs and tests/test_docstrings.py see the whole numpydoc section;
a change to the meaning of a shared parameter is made here, once, for every function that
takes it.
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable)

#: name -> numpydoc lines (``name : type`` and its indented description).
PARAMETERS: dict[str, str] = {
    # the CPM of a set of size classes (docs/cpm.md)
    "cpm_classes": """\
d : array_like
    Class diameters (um).
y : array_like
    Solid volume fractions of the classes (sum 1).
beta : array_like
    Residual packing densities of the classes (0..1).""",
    "cpm_K": """\
K : float
    Compaction index (docs/cpm.md; 9 in the paper).""",
    # spheres in a cube
    "radii": """\
radii : array_like
    Sphere radii (um).""",
    "box_edge": """\
box_edge : float
    Edge of the cube (um).""",
    "positions_radii": """\
positions : array_like (N, 3)
    Centres (um).
radii : array_like (N,)
    Radii (um).""",
    "boundary": """\
boundary : {'walls', 'periodic'}
    The container's boundary.""",
    "band_range": """\
r_max, r_min : float
    Largest and smallest radius (um).
L : float
    Box edge (um).""",
    # a run of the pack-label-measure path
    "mix_options": """\
mix : Mix
    The dry blend.
options : PackOptions
    The packing.""",
    "max_memory_gb": """\
max_memory_gb : float, optional
    Memory budget (:func:`cempack.limits.memory_budget`).""",
    "n_particles": """\
n : float
    Number of particles.""",
    # files
    "input_file": """\
path : str or Path
    The file.
what : str
    What the file is, for the error message.""",
    "file": """\
path : str or Path
    The file.""",
    "stem": """\
stem : str
    The file name without ``.toml``.""",
    # figures
    "ax": """\
ax : matplotlib Axes, optional
    Where to draw; a new figure if None.""",
    "fit_data": """\
x, y : array_like
    The data the fit was made on.
ax : matplotlib Axes, optional
    Where to draw; a new figure if None.
labels : sequence of str, optional
    A label per point.""",
    "grid_free": """\
ax : matplotlib Axes, optional
    Where to draw; a new figure if None.
free : sequence of int, optional
    The materials that vary (default: those whose fraction varies on the grid).""",
}

_PLACEHOLDER = re.compile(r"^([ \t]*)%\((\w+)\)s[ \t]*$", re.MULTILINE)


def shared(fn: F) -> F:
    """Fill the ``%(name)s`` lines of ``fn``'s docstring with :data:`PARAMETERS` entries.

    Parameters
    ----------
    fn : callable
        A function or method whose docstring names entries (an unknown name fails at
        import, with a KeyError naming it).

    Returns
    -------
    callable
        ``fn``, its docstring filled in.
    """
    if fn.__doc__:
        fn.__doc__ = _PLACEHOLDER.sub(
            lambda m: textwrap.indent(PARAMETERS[m.group(2)], m.group(1)), fn.__doc__
        )
    return fn
