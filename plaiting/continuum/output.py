"""A continuum solve as files: a VTKHDF unstructured grid (ParaView) and a figure (PNG).

VTKHDF (version 2.2, ``UnstructuredGrid``, written with h5py only): the mesh's vertices
(z = 0) and triangles; point data ``velocity_m_per_s`` (3 components, the P2 field at the
vertices), ``pressure_Pa`` (the mean compressive stress, P1) and ``density_kg_per_m3``;
cell data ``rate_per_s`` (|D'|, cell mean), ``yielded_fraction`` (share of the cell's
quadrature weight where |tau| >= 0.99 sigma_0) and ``viscosity_Pa_s`` (cell mean).
"""

from __future__ import annotations

import h5py
import numpy as np

from plaiting.continuum.problem import Solution

VERSION = (2, 2)
VTK_TRIANGLE = 5


def vertex_fields(sol: Solution) -> dict[str, np.ndarray]:
    nd = sol.basis_u.nodal_dofs  # (2, n_vertices)
    u = sol.u[nd]
    p = sol.p[sol.basis_p.nodal_dofs[0]]
    rho = sol.density_nodes()[sol.basis_p.nodal_dofs[0]]
    return {"velocity_m_per_s": np.stack([u[0], u[1], np.zeros_like(u[0])], axis=1),
            "pressure_Pa": p, "density_kg_per_m3": rho}


def cell_fields(sol: Solution) -> dict[str, np.ndarray]:
    dx = sol.solver.cells.dx
    area = dx.sum(axis=1)
    return {"rate_per_s": (sol.rate() * dx).sum(axis=1) / area,
            "yielded_fraction": (sol.yielded() * dx).sum(axis=1) / area,
            "viscosity_Pa_s": (sol.viscosity() * dx).sum(axis=1) / area}


def write_vtkhdf(sol: Solution, path: str) -> None:
    mesh = sol.basis_u.mesh
    pts = np.zeros((mesh.p.shape[1], 3))
    pts[:, :2] = mesh.p.T
    t = mesh.t.T.astype(np.int64)
    with h5py.File(path, "w") as f:
        root = f.create_group("VTKHDF")
        root.attrs["Version"] = np.array(VERSION, dtype=np.int64)
        root.attrs.create("Type", np.bytes_("UnstructuredGrid"),
                          dtype=h5py.string_dtype("ascii", len("UnstructuredGrid")))
        root["NumberOfPoints"] = np.array([len(pts)], dtype=np.int64)
        root["NumberOfCells"] = np.array([len(t)], dtype=np.int64)
        root["NumberOfConnectivityIds"] = np.array([t.size], dtype=np.int64)
        root["Points"] = pts
        root["Connectivity"] = t.ravel()
        root["Offsets"] = np.arange(0, t.size + 1, 3, dtype=np.int64)
        root["Types"] = np.full(len(t), VTK_TRIANGLE, dtype=np.uint8)
        pd = root.create_group("PointData")
        for k, v in vertex_fields(sol).items():
            pd[k] = v
        cd = root.create_group("CellData")
        for k, v in cell_fields(sol).items():
            cd[k] = v


def figure(cp, sol: Solution, res: dict, path: str, title: str = "") -> None:
    """Speed with the yielded region, and the wall normal stresses, to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    from plaiting.continuum.answers import walls

    mesh = sol.basis_u.mesh
    tri = Triangulation(mesh.p[0], mesh.p[1], mesh.t.T)
    vf = vertex_fields(sol)
    speed = np.hypot(vf["velocity_m_per_s"][:, 0], vf["velocity_m_per_s"][:, 1])
    cf = cell_fields(sol)
    fig, ax = plt.subplots(1, 3, figsize=(15, 6.5), gridspec_kw={"width_ratios": [1.2, 1.2, 1]})
    v_in = cp.inflow_speed_m_per_s
    im = ax[0].tripcolor(tri, speed / v_in, shading="gouraud", cmap="viridis")
    fig.colorbar(im, ax=ax[0], label="speed / V_in")
    ax[0].set_title(f"speed (feed speed V_in = {v_in:.3g} m/s)")
    im = ax[1].tripcolor(tri, facecolors=cf["yielded_fraction"], cmap="Reds", vmin=0, vmax=1)
    fig.colorbar(im, ax=ax[1], label="yielded share of cell")
    ax[1].set_title(f"yielded (|tau| >= 0.99 sigma_0): "
                    f"{100 * res['yielded_fraction']:.0f} % of the area")
    for a in ax[:2]:
        a.set_aspect("equal")
        a.set_xlabel("x (m)")
        a.set_ylabel("y (m)")
    _, _, prof = walls(cp, sol)
    for name, style in (("bend_inner", "-"), ("bend_outer", "--")):
        pr = prof[name]
        ax[2].plot(pr["position"], pr["sigma_n_Pa"], style, label=name)
    ax[2].axhline(0.0, color="k", lw=0.5)
    ax[2].set_xlabel("angle from the bend entry (deg)")
    ax[2].set_ylabel("wall normal stress sigma_n (Pa); < 0: gap")
    ax[2].legend()
    ax[2].set_title(f"flux asymmetry {res['flux_asymmetry']:+.3f}, "
                    f"tilt rate {res['tilt_rate_deg_per_s']:+.3g} deg/s")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
