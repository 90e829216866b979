"""The shape functions at the quadrature points: the arrays the solver weighs and assembles.

The velocity is Taylor-Hood P2 (vector) and the mean compressive stress p is P1. On every
cell, :class:`_Cells` evaluates once, at the quadrature points, what each velocity shape
function contributes to the deviatoric rate of strain (D'_xx, D'_xy: D' is traceless and
symmetric, so these two fix it, D'_yy = -D'_xx), its divergence and its value, and the
values of the pressure shape functions; :class:`_Facets` does the same on the facets of one
named boundary, with the shape functions' normal and tangential parts (t = (-n_y, n_x)),
the facet lengths h and the points' coordinates, which a wall's penalty, friction and
velocity need. The mesh does not change during a solve, so neither do these arrays: each
Picard iteration of :class:`~plaiting.continuum.stokes.Solver` only weighs them with the
iterate's coefficients (viscosity, friction, density) and sums them into the sparse system.
:func:`_at` evaluates a field from its dofs at the same points.
"""

from __future__ import annotations

import numpy as np
from skfem import Basis, ElementTriP1, FacetBasis


def _dev(G):
    """Deviatoric rate of strain D' from the velocity gradient G (2, 2, ...)."""
    D = 0.5 * (G + np.swapaxes(G, 0, 1))
    tr = 0.5 * (D[0, 0] + D[1, 1])
    Dp = D.copy()
    Dp[0, 0] = D[0, 0] - tr
    Dp[1, 1] = D[1, 1] - tr
    return Dp


def _rate(G) -> np.ndarray:
    Dp = _dev(np.asarray(G))
    return np.sqrt(Dp[0, 0] ** 2 + Dp[0, 1] ** 2)


def _tangent(n):
    return np.stack([-n[1], n[0]])


def _dev_parts(G):
    """(a, b) = (D'_xx, D'_xy) of a velocity gradient G (2, 2, ...); D'_yy = -a."""
    return 0.5 * (G[0, 0] - G[1, 1]), 0.5 * (G[0, 1] + G[1, 0])


class _Cells:
    """Per-cell arrays of one basis: shape functions' deviatoric rates, divergence, values."""

    def __init__(self, bu: Basis, bp: Basis):
        nb = len(bu.basis)
        G = np.stack([np.asarray(bu.basis[i][0].grad) for i in range(nb)])
        self.a, self.b = _dev_parts(np.moveaxis(G, 0, 2))  # (nb, nel, nq)
        self.div = G[:, 0, 0] + G[:, 1, 1]
        self.val = np.stack([np.asarray(bu.basis[i][0].value) for i in range(nb)])
        self.psi = np.stack([np.asarray(bp.basis[k][0].value) for k in range(len(bp.basis))])
        self.dx = np.asarray(bu.dx)
        self.edofs, self.pdofs = bu.element_dofs, bp.element_dofs


class _Facets:
    """The same on one boundary, with the normal and tangential parts of the shape functions."""

    def __init__(self, mesh, find, elem):
        fb = FacetBasis(mesh, elem, facets=find, intorder=4)
        fp = FacetBasis(mesh, ElementTriP1(), facets=find, quadrature=(fb.X, fb.W))
        self.fb, self.fp = fb, fp
        nb = len(fb.basis)
        G = np.stack([np.asarray(fb.basis[i][0].grad) for i in range(nb)])
        self.a, self.b = _dev_parts(np.moveaxis(G, 0, 2))
        V = np.stack([np.asarray(fb.basis[i][0].value) for i in range(nb)])  # (nb, 2, nf, nq)
        n = np.asarray(fb.normals)
        t = _tangent(n)
        self.n, self.t = n, t
        self.vn = np.einsum("icfq,cfq->ifq", V, n)
        self.vt = np.einsum("icfq,cfq->ifq", V, t)
        self.val = V
        self.psi = np.stack([np.asarray(fp.basis[k][0].value) for k in range(len(fp.basis))])
        self.dx = np.asarray(fb.dx)
        nodes = mesh.facets[:, find]
        self.h = np.linalg.norm(mesh.p[:, nodes[1]] - mesh.p[:, nodes[0]], axis=0)[:, None]
        self.edofs, self.pdofs = fb.element_dofs, fp.element_dofs
        self.x = np.asarray(fb.global_coordinates().value)  # (2, nf, nq)


def _at(dofs_vec, edofs, arr):
    """Field sum_i c_i arr_i at the quadrature points: arr (nb, ..., nel, nq) -> (..., nel, nq)."""
    c = dofs_vec[edofs]  # (nb, nel)
    if arr.ndim == 3:
        return np.einsum("ie,ieq->eq", c, arr)
    return np.einsum("ie,iceq->ceq", c, arr)
