"""Particle packing: the container, the placement kernels and their checks.

* :func:`pack_spheres` - random sequential placement, largest first (paper, section 7).
* :func:`verify_packing` - independent check of the physical invariants.
"""

from .engine import Packing, pack_spheres
from .verify import PackingCheck, verify_packing

__all__ = ["Packing", "pack_spheres", "PackingCheck", "verify_packing"]
