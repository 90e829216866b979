"""Structured triangle meshes: the J-box (inlet duct, half-annulus bend, outlet duct), a
rectangle (the closed-form channels) and an annulus (Couette).

Every mesh is a grid of quadrilaterals in two index directions, each split into two
triangles along alternating diagonals (a checkerboard, so neither side of a duct is
favoured: a mesh with all diagonals one way has a handedness that shows up as a small
flux asymmetry). The J-box grid follows the centreline coordinates of
:meth:`plaiting.geometry.JBoxGeometry.centreline_coords`: index i along s (down the inlet
from its column top, round the bend in equal angles, up the outlet to the bed surface) and
j across the duct from the inner wall (q = 0) to the outer (q = w), so the cells are
quadrilaterals of the ducts and annular sectors of the bend, with no hanging nodes where the
parts meet (y = 0). The inlet's cells lengthen upward from the bend
(:func:`inlet_levels`), where the column is a sliding plug. Boundary facets are named from
the grid's indices (exact, no geometric tolerance): J-box ``inlet_top``,
``outlet_top``, ``inlet_inner``, ``inlet_outer``,
``bend_inner``, ``bend_outer``, ``outlet_inner``, ``outlet_outer`` (the wall parts of
:data:`plaiting.geometry.WALL_PARTS`); rectangle ``left``, ``right``, ``bottom``, ``top``;
annulus ``inner``, ``outer``.
"""

from __future__ import annotations

import math

import numpy as np
from skfem import MeshTri


def _grid_triangles(ni: int, nj: int, node, wrap_i: bool = False) -> np.ndarray:
    """Triangles (3, 2 ni nj) of a grid of ni x nj quads; ``node(i, j)`` the node index."""
    tris = []
    for i in range(ni):
        i1 = (i + 1) % ni if wrap_i else i + 1
        for j in range(nj):
            a, b, c, d = node(i, j), node(i1, j), node(i1, j + 1), node(i, j + 1)
            if (i + j) % 2 == 0:
                tris += [(a, b, c), (a, c, d)]
            else:
                tris += [(a, b, d), (b, c, d)]
    return np.asarray(tris, dtype=np.int64).T


def _orient(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Counter-clockwise triangles."""
    x, y = p[0][t], p[1][t]
    area = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0])
    t = t.copy()
    neg = area < 0
    t[1, neg], t[2, neg] = t[2, neg].copy(), t[1, neg].copy()
    return t


def _with_named(mesh: MeshTri, named: dict[str, list[tuple[int, int]]]) -> MeshTri:
    """The mesh with boundaries given as lists of node pairs."""
    f = mesh.facets
    key = {(int(min(a, b)), int(max(a, b))): k for k, (a, b) in enumerate(f.T)}
    bnd = {}
    for name, pairs in named.items():
        bnd[name] = np.array(sorted(key[(min(a, b), max(a, b))] for a, b in pairs),
                             dtype=np.int64)
    return MeshTri(mesh.p, mesh.t, _boundaries=bnd)


def rectangle(x0: float, x1: float, y0: float, y1: float, nx: int, ny: int) -> MeshTri:
    """[x0, x1] x [y0, y1] in nx x ny quads; boundaries left, right, bottom, top."""
    xs, ys = np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1)

    def node(i, j):
        return i * (ny + 1) + j

    X, Y = np.meshgrid(xs, ys, indexing="ij")
    p = np.stack([X.ravel(), Y.ravel()])
    t = _orient(p, _grid_triangles(nx, ny, node))
    named = {
        "left": [(node(0, j), node(0, j + 1)) for j in range(ny)],
        "right": [(node(nx, j), node(nx, j + 1)) for j in range(ny)],
        "bottom": [(node(i, 0), node(i + 1, 0)) for i in range(nx)],
        "top": [(node(i, ny), node(i + 1, ny)) for i in range(nx)],
    }
    return _with_named(MeshTri(p, t), named)


def annulus(a: float, b: float, nr: int, ntheta: int) -> MeshTri:
    """The full ring a <= r <= b: ntheta sectors by nr; boundaries inner, outer."""
    th = np.linspace(0.0, 2 * math.pi, ntheta, endpoint=False)
    rs = np.linspace(a, b, nr + 1)

    def node(i, j):
        return (i % ntheta) * (nr + 1) + j

    T, R = np.meshgrid(th, rs, indexing="ij")
    p = np.stack([(R * np.cos(T)).ravel(), (R * np.sin(T)).ravel()])
    t = _orient(p, _grid_triangles(ntheta, nr, node, wrap_i=True))
    named = {
        "inner": [(node(i, 0), node(i + 1, 0)) for i in range(ntheta)],
        "outer": [(node(i, nr), node(i + 1, nr)) for i in range(ntheta)],
    }
    return _with_named(MeshTri(p, t), named)


INLET_GROWTH = 1.0  # inlet cells lengthen by this fraction of a cell per duct width above y=0
INLET_MAX = 4.0  # ... up to this many cells


def inlet_levels(fill_m: float, width_m: float, cell_m: float) -> np.ndarray:
    """Heights (descending, fill to 0) of the inlet's node rows: cells of ``cell_m`` at the
    bend, lengthening upward (the column above the bend is a plug: nothing to resolve)."""
    ys = [0.0]
    while ys[-1] < fill_m - 1e-12:
        d = cell_m * min(1.0 + INLET_GROWTH * ys[-1] / width_m, INLET_MAX)
        ys.append(ys[-1] + d)
    ys = np.asarray(ys)
    if len(ys) > 2 and ys[-1] - fill_m > 0.5 * (ys[-1] - ys[-2]):
        ys = ys[:-1]
    ys = ys * (fill_m / ys[-1])
    return ys[::-1].copy()


def jbox_counts(width_m: float, inner_radius_m: float, fill_m: float, bed_m: float,
                cell_m: float) -> tuple[int, int, int, int]:
    """(cells across, down the inlet column, round the bend, up the outlet bed)."""
    nq = max(2, math.ceil(width_m / cell_m - 1e-9))
    ni = len(inlet_levels(fill_m, width_m, cell_m)) - 1
    nb = max(4, math.ceil(math.pi * (inner_radius_m + 0.5 * width_m) / cell_m - 1e-9))
    no = max(1, math.ceil(bed_m / cell_m - 1e-9))
    return nq, ni, nb, no


def jbox(width_m: float, inner_radius_m: float, fill_m: float, bed_m: float,
         cell_m: float) -> MeshTri:
    """The J-box from the inlet column's top (y = fill_m) to the outlet bed's surface
    (y = bed_m), cells about ``cell_m``; boundaries as in the module docstring."""
    a, w = inner_radius_m, width_m
    nq, ni, nb, no = jbox_counts(w, a, fill_m, bed_m, cell_m)
    ns = ni + nb + no
    q = np.linspace(0.0, w, nq + 1)
    y_in = inlet_levels(fill_m, w, cell_m)
    xs, ys = [], []
    for i in range(ns + 1):
        if i <= ni:
            y = y_in[i]
            x = -a - q
            yy = np.full_like(q, y)
        elif i < ni + nb:
            theta = math.pi + math.pi * (i - ni) / nb
            x, yy = (a + q) * math.cos(theta), (a + q) * math.sin(theta)
        else:
            y = bed_m * (i - ni - nb) / no
            x, yy = a + q, np.full_like(q, y)
        xs.append(x)
        ys.append(yy)
    p = np.stack([np.concatenate(xs), np.concatenate(ys)])

    def node(i, j):
        return i * (nq + 1) + j

    t = _orient(p, _grid_triangles(ns, nq, node))

    def side(i0, i1, j):
        return [(node(i, j), node(i + 1, j)) for i in range(i0, i1)]

    named = {
        "inlet_top": [(node(0, j), node(0, j + 1)) for j in range(nq)],
        "outlet_top": [(node(ns, j), node(ns, j + 1)) for j in range(nq)],
        "inlet_inner": side(0, ni, 0), "inlet_outer": side(0, ni, nq),
        "bend_inner": side(ni, ni + nb, 0), "bend_outer": side(ni, ni + nb, nq),
        "outlet_inner": side(ni + nb, ns, 0), "outlet_outer": side(ni + nb, ns, nq),
    }
    return _with_named(MeshTri(p, t), named)
