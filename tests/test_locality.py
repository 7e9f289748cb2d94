"""The neighbour grid of the packing kernels (``_locality``) against its literal twins: the
window walk visits exactly the cells within reach, once each, and the searches built on it
(clearance, gather, the sorted layout) find what a loop over every sphere finds."""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import pytest

from cempack.simulation.packing import _locality as G
from cempack.simulation.packing.core import band_table, linked_grid

from .naive import naive_clearance, naive_window_cells


@nb.njit(inline="always")
def _collect(cell, ctx, st):
    out, cnt = st
    out[cnt] = cell
    return (out, cnt + 1), cnt + 1 == ctx


@nb.njit
def _window(grid, b, x, y, z, reach, periodic, stop_after):
    out = np.empty(grid.band_n[b] ** 3 + 1, dtype=np.int64)
    (out, cnt), stopped = G.visit_window(
        grid, b, x, y, z, reach, periodic, _collect, stop_after, (out, 0)
    )
    return out[:cnt], stopped


def _spheres(seed, n, L, periodic):
    rng = np.random.default_rng(seed)
    rad = np.sort(rng.uniform(0.2, 2.0, n))[::-1].copy()
    lo = np.zeros((n, 1)) if periodic else rad[:, None]
    pos = lo + rng.uniform(0, 1, (n, 3)) * ((L if periodic else L - 2 * rad[:, None]) - 0.0)
    grid = linked_grid(rad.max(), rad.min(), L, n)
    for j in range(n):
        G.insert(j, pos, rad, grid)
    return pos, rad, grid


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_the_window_visits_each_cell_within_reach_once(seed, periodic):
    rng = np.random.default_rng(seed)
    L = 20.0
    band_R, band_cs, band_n, band_off = band_table(2.0, 0.2, L)
    grid = G.CellGrid(
        band_R, band_cs, band_n, band_off, np.zeros(1, np.int64), np.zeros(1, np.int64)
    )
    for _ in range(40):
        b = int(rng.integers(band_R.size))
        x = rng.uniform(0, L, 3)
        reach = float(rng.uniform(0, 0.6 * L))
        cells, stopped = _window(grid, b, *x, reach, periodic, -1)
        want = naive_window_cells(x, reach, band_cs[b], band_n[b], band_off[b], periodic)
        assert not stopped
        assert sorted(cells.tolist()) == sorted(want)  # every cell, none twice


def test_the_window_stops_when_the_visitor_says_so():
    band_R, band_cs, band_n, band_off = band_table(2.0, 0.2, 20.0)
    grid = G.CellGrid(
        band_R, band_cs, band_n, band_off, np.zeros(1, np.int64), np.zeros(1, np.int64)
    )
    cells, stopped = _window(grid, 2, 10.0, 10.0, 10.0, 3.0, False, 5)
    assert stopped and cells.size == 5


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("seed", range(3))
def test_clearance_and_gather_find_what_a_loop_over_every_sphere_finds(seed, periodic):
    L = 16.0
    pos, rad, grid = _spheres(seed, 120, L, periodic)
    rng = np.random.default_rng(100 + seed)
    buf = np.empty(2, dtype=np.int64)  # small: gather must grow it
    for _ in range(60):
        x = rng.uniform(0, L, 3)
        r_reach = float(rng.uniform(0.1, 2.0))
        r_floor = float(rng.uniform(0.0, r_reach))
        got = G.clearance(*x, r_reach, r_floor, pos, rad, grid, L, periodic)
        want = naive_clearance(x, r_reach, r_floor, pos.tolist(), rad.tolist(), L, periodic)
        assert got == pytest.approx(want, abs=1e-12) or (math.isinf(got) and got == want)
        reach0 = float(rng.uniform(0.0, 3.0))
        buf, cnt = G.gather(*x, reach0, buf, pos, grid, L, periodic)
        found = buf[:cnt].tolist()
        assert len(found) == len(set(found))
        for j in range(rad.size):  # every sphere within reach0 + R_b on every axis is found
            b = G.band_of(rad[j], grid.band_R)
            d = np.abs(x - pos[j])
            if periodic:
                d = np.minimum(d, L - d)
            if np.all(d <= reach0 + grid.band_R[b]):
                assert j in found


@pytest.mark.parametrize("seed", range(3))
def test_the_sorted_layout_holds_the_linked_grid_cell_by_cell(seed):
    pos, rad, grid = _spheres(seed, 200, 16.0, False)
    cells, xyzr = G.sorted_cells(grid, pos, rad)
    assert sorted(cells.members.tolist()) == list(range(rad.size))
    for c in range(grid.head.size):
        linked, j = [], grid.head[c]
        while j >= 0:
            linked.append(int(j))
            j = grid.nxt[j]
        assert cells.members[cells.start[c] : cells.start[c + 1]].tolist() == linked
    np.testing.assert_array_equal(xyzr[:, :3], pos[cells.members])
    np.testing.assert_array_equal(xyzr[:, 3], rad[cells.members])
    members, start, bnd = G.cell_sort(
        pos, rad, *band_table(rad.max(), rad.min(), 16.0), grid.head.size
    )
    for c in range(grid.head.size):  # the same cells from positions, in increasing order
        assert members[start[c] : start[c + 1]].tolist() == sorted(
            cells.members[cells.start[c] : cells.start[c + 1]].tolist()
        )
