"""Recorded packings: the same inputs give the same packing, byte for byte, across refactors.

The hashes were recorded on main at 04bd3e7, before the restructuring of
``cempack.simulation.packing``
(issue 12), from the positions, radii and input indices of each packing (and the labels of
the paper paste). A change of one of them means the placement itself changed: only a change
of algorithm may do that, and it must then re-record them with a reason in the commit.

Re-recorded since: ``periodic_continuous_saturated`` and ``periodic_continuous_jammed``
(issue 13), because free-region entries are now dropped only when an exact test proves them
covered (before, the finest ones were dropped after a few failed draws and the placement
stopped with room left), and covered entries are dropped before they are split, which
changes the lists candidates are drawn from (the distribution stays uniform over the free
region; the lattice and dense cases are unchanged). ``walls_lattice_saturated`` (issue 16),
because on a lattice free-region sampling now draws from the free lattice points themselves,
found exactly when it starts, instead of from voxels split after failed draws (the other
cases never sample free regions on a lattice, and are unchanged).
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from cempack.simulation.packing import pack_spheres

RECORDED = {
    "walls_lattice": "ea5221c60c5226f72571f10737ee87a21035e7d9ce2d1ce392bb8f8c538ff185",
    "periodic_continuous_saturated": (
        "3e9bc75da97f7c6536af0f76c0e0a0894c2eba216d7bfa7d5f909292108cfaeb"
    ),
    "periodic_continuous_jammed": (
        "5970ccc205f43d824cc7753be15cba229f8e23d517511f62bcd3e6b6c71f6a21"
    ),
    "walls_lattice_saturated": "98ef5aabe741c4bf23ff577f862892b933ead648c6469552f95a71e4503d7b27",
    "dense_periodic": "fae61138b494f7aedf3d2d7537c8c6a30aac5292142c8cdcb5221ad7558fd5f4",
    "auto_walls": "b42f8235c130b0972252a1876c5eba7bd226a6ce26e89fb742c4668fd2568148",
    "paper_paste_box150": "3f87afe022cca49a1fd5cc042c696e768813e53598fc84f52eb86603efb7b04c",
}


def _hash(p, *extra) -> str:
    m = hashlib.sha256()
    for a in (p.positions, p.radii, p.index, *extra):
        m.update(np.ascontiguousarray(a).tobytes())
    return m.hexdigest()


def _walls_lattice():
    rng = np.random.default_rng(7)
    r = np.concatenate([np.full(30, 6.0), rng.uniform(1.0, 3.0, 400)])
    return _hash(pack_spheres(r, 80.0, boundary="walls", resolution=1.0, seed=3))


def _periodic_saturated():
    # 0.366 solid fraction, just below saturation: most spheres need free-region sampling
    p = pack_spheres(np.full(700, 1.0), 20.0, boundary="periodic", seed=5, on_jam="stop")
    assert p.stats["tracked_attempts"] > 0 and not p.jammed
    return _hash(p)


def _periodic_jammed():
    p = pack_spheres(np.full(900, 1.0), 20.0, boundary="periodic", seed=5, on_jam="stop")
    assert p.jammed and p.jam["criterion"] == "no_room"
    return _hash(p)


def _walls_lattice_saturated():
    p = pack_spheres(
        np.full(300, 1.0), 16.0, boundary="walls", resolution=0.5, seed=2, on_jam="stop"
    )
    assert p.stats["tracked_attempts"] > 0
    return _hash(p)


def _dense_periodic():
    L = (400 * 4 / 3 * np.pi * 0.5**3 / 0.60) ** (1 / 3)
    p = pack_spheres(np.full(400, 0.5), L, boundary="periodic", algorithm="dense", seed=1)
    return _hash(p)


def _auto_walls():
    r = np.concatenate([np.full(20, 5.0), np.full(1500, 0.5)])
    L = (np.sum(4 / 3 * np.pi * r**3) / 0.45) ** (1 / 3)
    p = pack_spheres(r, L, boundary="walls", algorithm="auto", seed=4)
    assert p.stats["placed_by_dense"] > 0
    return _hash(p)


def _paper_paste():
    from cempack.workflows.paper import (
        load_paper_materials,
        paper_mix,
        paper_pack_options,
        paper_pastes,
    )
    from cempack.workflows.pipeline import run_pack

    paste = paper_pastes()[0]
    opts = paper_pack_options(paste, seed=0, box_edge=150.0)
    run = run_pack(paper_mix(paste, load_paper_materials()), **opts)
    return _hash(run.packing, run.material, run.is_pc)


CASES = {
    "walls_lattice": _walls_lattice,
    "periodic_continuous_saturated": _periodic_saturated,
    "periodic_continuous_jammed": _periodic_jammed,
    "walls_lattice_saturated": _walls_lattice_saturated,
    "dense_periodic": _dense_periodic,
    "auto_walls": _auto_walls,
    "paper_paste_box150": _paper_paste,
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_packing_is_byte_identical_to_the_recorded_one(name):
    assert CASES[name]() == RECORDED[name]
