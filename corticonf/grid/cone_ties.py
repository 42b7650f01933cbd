"""The ties of an atlas with cone charts (:mod:`corticonf.grid.cone_charts`): every chart's
ghost cells and their scalar and vector tie rows, each reading owned cells only.

:func:`cone_tie_matrices` assembles them from the cylinders' own cut ties, the converted
cylinder cells read from the cone charts and the cone charts' rings read from the cylinders;
:func:`copied_offset` places a copied (uncovered) cylinder cell at its own point.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from corticonf.grid.cone_stencils import cone_stencils, cylinder_stencils

__all__ = ["cone_tie_matrices", "copied_offset"]


def copied_offset(
    chart, g, i: int, cells: np.ndarray, face_z: np.ndarray, bary: np.ndarray
) -> np.ndarray:
    """How far each cell's centre lies from the mesh point its face and barycentric
    coordinates name (0 where a triangle holds the centre).

    A cell that no rasterised triangle holds, in a ghost row next to a zero above all,
    copies the face, barycentric coordinates and frame shift of the nearest covered cell
    (:func:`~corticonf.grid.cylinders.cylinder_charts`), so it names that cell's point; its
    own ``zeta`` is that point's plus this offset (a translation in the flat structure):
    ``centre - (face point + shift)``, the shift from the face's frame into the chart's
    (:attr:`~corticonf.grid.cylinder_gluing.CylinderGluing.cell_shift`)."""
    U, V = chart.centres()
    p = U.ravel()[cells] + 1j * V.ravel()[cells]
    d = p - np.sum(bary * face_z, axis=1) - np.asarray(g.cell_shift[i]).ravel()[cells]
    wrap = float(g.circumference[i])
    return d - wrap * np.round(d.real / wrap)


def cone_tie_matrices(g, cyl, charts, cone_info, converted, offsets):
    """The ghost cells of every chart and their scalar and vector tie rows, every tie reading
    owned cells: the cylinders' own cut ties but those converted (1), the converted cylinder
    cells read from the cone charts (2), the cone charts' rings read from the cylinders (3),
    then one substitution (a tie reading a converted cell reads that cell's tie)."""
    ncyl = len(cyl)
    Z = np.asarray(g.face_z, dtype=complex)
    lab = np.asarray(g.face_chart, dtype=np.int64)
    N = int(offsets[-1])
    owned_all = np.concatenate([c.owned.ravel() for c in charts])
    # rows of every ghost: (global row index) -> sparse row over N, scalar and vector
    ghost_rows: dict[int, list] = {i: [] for i in range(len(charts))}

    def add_rows(chart_i, cells, cols, vals, jac):
        ghost_rows[chart_i].append((np.asarray(cells), cols, vals, np.asarray(jac, dtype=complex)))

    # (1) the cylinders' own ghost rows (cut ties), but those converted
    conv_set = [np.zeros(c.lam.size, dtype=bool) for c in cyl]
    for i, cells, _, _ in converted:
        conv_set[i][cells] = True
    for i in range(ncyl):
        T = g.ties[i].tocsr()
        keep = ~conv_set[i][g.ghost[i]]
        rows = np.flatnonzero(keep)
        Tk = T[rows].tocoo()
        cells = g.ghost[i][rows]
        ghost_rows[i].append(("csr", cells, Tk))
    # (2) converted cylinder cells from the cone charts
    for i, cells, cc, wc in converted:
        cols, vals = cone_stencils(charts[cc.chart], offsets[cc.chart], wc)
        k = cc.order
        jac = (k + 1) * wc**k  # X_z = (dzeta/dw) X_w
        add_rows(i, cells, cols, vals, jac)
    # (3) the cone charts' ghost rings from the cylinders
    for cc in cone_info:
        c = charts[cc.chart]
        ring = np.flatnonzero((c.inside & ~c.owned).ravel())
        iy, ix = np.divmod(ring, c.shape[1])
        wr = (c.u0 + ix * c.hx) + 1j * (c.v0 + iy * c.hy)
        fr = cc.cell_face.ravel()[ring]
        br = cc.cell_bary.reshape(-1, 3)[ring]
        # the same mesh point in its face's own cylinder frame (face and barycentric
        # coordinates, as the converted cells above)
        q = np.sum(br * Z[fr], axis=1)
        cols, vals = cylinder_stencils(cyl, offsets, g, lab[fr], q)
        jac = 1.0 / ((cc.order + 1) * wr**cc.order)  # X_w = (dw/dzeta) X_z
        add_rows(cc.chart, ring, cols, vals, jac)
    # assemble per chart: scalar ties S_i and vector ties J_i (rows = ghost cells, sorted)
    ghosts, S, Vt = [], [], []
    for i in range(len(charts)):
        cells_l, r_l, c_l, v_l, j_l = [], [], [], [], []
        base = 0
        for item in ghost_rows[i]:
            if isinstance(item[0], str):
                _, cells, Tk = item
                cells_l.append(cells)
                r_l.append(base + Tk.row)
                c_l.append(Tk.col)
                v_l.append(Tk.data)
                j_l.append(np.ones(Tk.data.size, dtype=complex))
            else:
                cells, cols, vals, jac = item
                cells_l.append(cells)
                r_l.append(base + np.repeat(np.arange(cells.size), cols.shape[1]))
                c_l.append(cols.ravel())
                v_l.append(vals.ravel())
                j_l.append(np.repeat(jac, cols.shape[1]))
            base += cells_l[-1].size
        cells = np.concatenate(cells_l) if cells_l else np.zeros(0, dtype=np.int64)
        rr = np.concatenate(r_l) if r_l else np.zeros(0, dtype=np.int64)
        cc_ = np.concatenate(c_l) if c_l else np.zeros(0, dtype=np.int64)
        vv = np.concatenate(v_l) if v_l else np.zeros(0)
        jj = np.concatenate(j_l) if j_l else np.zeros(0, dtype=complex)
        order = np.argsort(cells, kind="stable")
        inv = np.empty_like(order)
        inv[order] = np.arange(order.size)
        if np.unique(cells).size != cells.size:
            raise ValueError(f"chart {i}: a ghost cell is tied twice")  # pragma: no cover
        ghosts.append(cells[order])
        shape = (cells.size, N)
        S.append(sp.csr_matrix((vv, (inv[rr], cc_)), shape=shape))
        Vt.append(sp.csr_matrix((vv * jj, (inv[rr], cc_)), shape=shape))
    # one substitution: a tie reading a converted cylinder cell reads that cell's tie
    conv_global = np.zeros(N, dtype=bool)
    for i, cells, _, _ in converted:
        conv_global[offsets[i] + cells] = True
    rows_s = sp.vstack([S[i] for i in range(len(charts))]).tocsr()
    rows_v = sp.vstack([Vt[i] for i in range(len(charts))]).tocsr()
    gidx = np.concatenate([offsets[i] + ghosts[i] for i in range(len(charts))])
    # (N, N) maps: a converted cell -> its tie row (identity for every other column)
    conv_rows = np.flatnonzero(conv_global[gidx])
    Pm = sp.csr_matrix(
        (np.ones(conv_rows.size), (gidx[conv_rows], np.arange(conv_rows.size))),
        shape=(N, conv_rows.size),
    )
    keep_cols = sp.diags((~conv_global).astype(np.float64))
    sub_s = keep_cols + Pm @ rows_s[conv_rows]  # (N, N)
    sub_v = keep_cols.astype(complex) + Pm @ rows_v[conv_rows]
    ties, vties = [], []
    for i in range(len(charts)):
        Si = (S[i] @ sub_s).tocsr()
        Vi = (Vt[i] @ sub_v).tocsr()
        Si.eliminate_zeros()
        Vi.eliminate_zeros()
        bad = ~owned_all[Si.indices]
        if bad.any():
            raise ValueError(
                f"chart {i}: a tie reads a cell that is not owned after the substitution"
            )  # pragma: no cover - a bug guard
        ties.append(Si)
        vties.append(Vi)
    return ghosts, ties, vties, conv_global
