"""Particle packing: sphere packings in a cube behind one seam, and their independent check.

* :func:`pack_spheres` - pack radii in a box with a named algorithm (the registry,
  :mod:`cempack.simulation.packing.registry`); :func:`register_algorithm` adds one from outside.
* ``rsa`` - :func:`~cempack.simulation.packing.rsa.pack_rsa`, the paper's random sequential
placement,
  largest first (paper, section 7; docs/placement.md).
* ``dense`` - :func:`~cempack.simulation.packing.dense.pack_dense`, FIRE minimisation of the overlap
  energy for solid fractions random placement cannot reach (docs/dense.md).
* ``split`` - :func:`~cempack.simulation.packing.split.pack_split`, the same placement in
  subdomains run as Dask tasks, for packings beyond one machine (docs/placement.md).
* ``auto`` - :func:`~cempack.simulation.packing.auto.pack_auto`, the first while it can proceed, the
  second for what it left out.
* :func:`verify_packing` - the physical invariants, checked by code that shares nothing with
  the algorithms.

Layout: :mod:`~cempack.simulation.packing.core` (the :class:`Packing` result, input checks, size
bands, threads), one module per algorithm, their numba kernels in ``_rsa_kernels`` and
``_fire_kernels`` on the neighbour grid of ``_locality`` and the primitives of ``_primitives``.
"""

from . import auto, dense, rsa, split
from .auto import pack_auto
from .core import Packing
from .dense import pack_dense
from .registry import (
    Algorithm,
    Cost,
    Option,
    algorithms,
    get_algorithm,
    pack_spheres,
    register_algorithm,
)
from .relax import relax_sweeps
from .rsa import pack_rsa
from .split import pack_split
from .verify import ContactNetwork, PackingCheck, contact_network, verify_packing

register_algorithm(
    "rsa",
    pack_rsa,
    options=rsa.OPTIONS,
    on_jam=("raise", "stop", "defer"),
    description="the paper's random sequential placement, largest first",
    cost=rsa.COST,
)
register_algorithm(
    "dense",
    pack_dense,
    options=dense.OPTIONS,
    description="FIRE minimisation of the overlap energy (exact radii, continuous positions)",
    cost=dense.COST,
)
register_algorithm(
    "auto",
    pack_auto,
    options=auto.OPTIONS,
    description="the paper's placement while it proceeds, then FIRE for the rest",
    cost=auto.COST,
)
register_algorithm(
    "split",
    pack_split,
    options=split.OPTIONS,
    on_jam=("raise", "stop", "defer"),
    description="the paper's placement split into subdomains run as Dask tasks (walls)",
    cost=split.COST,
)

__all__ = [
    "Packing",
    "pack_spheres",
    "register_algorithm",
    "algorithms",
    "get_algorithm",
    "Algorithm",
    "Option",
    "Cost",
    "pack_rsa",
    "pack_dense",
    "pack_auto",
    "pack_split",
    "PackingCheck",
    "verify_packing",
    "contact_network",
    "relax_sweeps",
    "ContactNetwork",
]
