"""Regions: the connected sets of grid cells that no crossing curve separates, each with the
certified number of unstable roots of one spectrum at a representative point (the cell farthest
from every boundary), cross-checked against the crossing directions (counts propagated from the
largest region) and against the per-cell counts of the grid fill (disagreeing cells recomputed).

The count at a representative point is ``certify.count_roots`` (argument principle in ball
arithmetic: proven); where it cannot be certified the region says so (``certified`` False) and
carries a collocation count."""
from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.ndimage import distance_transform_edt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..certify import count_roots
from ._family import arrays_of
from ._result import Region
from ._tracking import colloc_cells, derived


def _cuts(book, nx, ny):
    cut_h = np.zeros((ny, max(nx - 1, 0)), bool)
    jump_h = np.zeros(cut_h.shape, int)
    cut_v = np.zeros((max(ny - 1, 0), nx), bool)
    jump_v = np.zeros(cut_v.shape, int)
    for (kind, line, i), lst in book.rec.items():
        if kind == "h":
            cut_h[line, i] = True
            jump_h[line, i] += sum(r[2] for r in lst)
        else:
            cut_v[i, line] = True
            jump_v[i, line] += sum(r[2] for r in lst)
    return cut_h, jump_h, cut_v, jump_v


def _label_regions(cut_h, cut_v, nx, ny):
    idx = np.arange(nx * ny).reshape(ny, nx)
    a = np.concatenate([idx[:, :-1][~cut_h], idx[:-1, :][~cut_v]])
    b = np.concatenate([idx[:, 1:][~cut_h], idx[1:, :][~cut_v]])
    g = coo_matrix((np.ones(a.size, np.int8), (a, b)), shape=(nx * ny, nx * ny))
    n, lab = connected_components(g, directed=False)
    # relabel by size (largest region first)
    sizes = np.bincount(lab, minlength=n)
    order = np.argsort(-sizes, kind="stable")
    rank = np.empty(n, int)
    rank[order] = np.arange(n)
    return rank[lab].reshape(ny, nx).astype(np.int32), n


def _boundary_distance(cut_h, cut_v, nx, ny):
    """0 for cells next to a cut edge, else the Euclidean distance (in cells) to such a cell."""
    adj = np.zeros((ny, nx), bool)
    adj[:, :-1] |= cut_h
    adj[:, 1:] |= cut_h
    adj[:-1, :] |= cut_v
    adj[1:, :] |= cut_v
    if not adj.any():
        return np.full((ny, nx), float(max(nx, ny)))
    return distance_transform_edt(~adj)


def _region_count(fam, xv, yv, N, M):
    """(count, certified, note) of the unstable roots at a representative point: the certified
    argument-principle count (``certify.count_roots``); if that is not possible or not certified,
    the count of a dense collocation at a higher degree, uncertified, and a note why."""
    try:
        dde = fam(xv, yv)
    except Exception as exc:  # noqa: BLE001 - user code: this region's count stays unknown
        return -1, False, f"the family failed at ({xv:g}, {yv:g}): {type(exc).__name__}: {exc}"
    try:
        rc = count_roots(dde, 0.0)
        if rc.certified and rc.on_boundary == 0:
            return int(rc), True, None
        note = (f"count at ({xv:g}, {yv:g}) not certified: {rc.message}" if not rc.certified
                else f"{rc.on_boundary} root(s) on the imaginary axis at ({xv:g}, {yv:g})")
    except ValueError as exc:  # a size limit of the certificate
        note = f"no certified count at ({xv:g}, {yv:g}): {exc}"
    A0, taus, As = arrays_of(dde, max(len(dde.delays), 1))
    roots = colloc_cells(A0[None], taus[None], As[None], [0], max(N, 24), M, extra=6 * M)[0]
    return int(derived(roots[None])[1][0]), False, note


def _representatives(labels, dist, failed, nreg):
    """Per region the cell farthest from the boundaries (a failed cell only if the region has no
    other); ties broken towards the window centre."""
    ny, nx = labels.shape
    jj, ii = np.mgrid[0:ny, 0:nx]
    tie = np.hypot((ii - (nx - 1) / 2) / nx, (jj - (ny - 1) / 2) / ny)
    score = np.where(failed, -1e9, dist - 1e-3 * tie)
    return ndimage.maximum_position(score, labels + 1, index=np.arange(1, nreg + 1))


def _edge_pairs(labels, cut_h, jump_h, cut_v, jump_v):
    """(region a, region b, count jump from a to b) for every cut grid edge."""
    la = np.concatenate([labels[:, :-1][cut_h], labels[:-1, :][cut_v]])
    lb = np.concatenate([labels[:, 1:][cut_h], labels[1:, :][cut_v]])
    return la, lb, np.concatenate([jump_h[cut_h], jump_v[cut_v]])


def _propagate(counts, la, lb, jp):
    """Counts propagated from the largest region with a known count through the crossing jumps of
    the edges between regions."""
    known = np.flatnonzero(np.asarray(counts) >= 0)
    if not known.size:
        return {}
    start = int(known[0])
    prop = {start: int(counts[start])}
    adj: dict = {}
    for a_, b_, j_ in zip(la, lb, jp):
        adj.setdefault(int(a_), []).append((int(b_), int(j_)))
        adj.setdefault(int(b_), []).append((int(a_), -int(j_)))
    stack = [start]
    while stack:
        a_ = stack.pop()
        for b_, j_ in adj.get(a_, ()):
            if b_ not in prop:
                prop[b_] = prop[a_] + j_
                stack.append(b_)
    return prop


def _recheck(fam, grid, xs, ys, cells, want, N, M):
    """Recompute disagreeing cells (in place in ``grid``): collocation at a higher degree, and
    where that still disagrees with the region's count ``want[j, i]``, the cell's own certified
    count (``certify.count_roots``; roots of high frequency times delay need a degree beyond the
    grid's).  Returns (cells recomputed, cells whose count was certified)."""
    N2 = max(int(1.5 * N), N + 8)
    n_cert = 0
    for j, i in cells:
        dde = fam(xs[i], ys[j])  # a cell that is not failed: the family worked here before
        A0, taus, As = arrays_of(dde, max(len(dde.delays), 1))
        roots = colloc_cells(A0[None], taus[None], As[None], [0], N2, M, extra=3 * M)[0]
        a, nu, rt, _, _ = derived(roots[None])
        if nu[0] != want[j, i]:
            try:
                rc = count_roots(dde, 0.0)
            except ValueError:  # a size limit of the certificate: the collocation count stays
                rc = None
            if rc is not None and rc.certified and rc.on_boundary == 0:
                nu[0] = int(rc)
                n_cert += 1
        grid["abscissa"][j, i], grid["n_unstable"][j, i], grid["rightmost"][j, i] = a[0], nu[0], rt[0]
        grid["collocated"][j, i] = True
    return len(cells), n_cert


def build_regions(fam, book, grid, xs, ys, N, M):
    """Regions of the grid cut by the crossings recorded in ``book``.

    Returns
    -------
    (regions, labels, dist, diag)
        list of Region, (ny, nx) labels, (ny, nx) distance to the boundaries, and the diagnostics
        (counts, consistency with the crossings and the cells, rechecked cells).
    """
    nx, ny = len(xs), len(ys)
    cut_h, jump_h, cut_v, jump_v = _cuts(book, nx, ny)
    labels, nreg = _label_regions(cut_h, cut_v, nx, ny)
    dist = _boundary_distance(cut_h, cut_v, nx, ny)
    sizes = np.bincount(labels.ravel(), minlength=nreg)
    failed = grid["failed"]
    regions, notes = [], set()
    for r, (j, i) in enumerate(_representatives(labels, dist, failed, nreg)):
        cnt, cert, note = _region_count(fam, xs[i], ys[j], N, M)
        if note:
            notes.add(note)
        regions.append(Region(r, (float(xs[i]), float(ys[j])), (int(i), int(j)), cnt, cert,
                              int(sizes[r]), float(grid["abscissa"][j, i]), None, labels))
    counts = np.array([rg.count for rg in regions])
    la, lb, jp = _edge_pairs(labels, cut_h, jump_h, cut_v, jump_v)
    between = la != lb
    prop = _propagate(counts, la[between], lb[between], jp[between])
    for rg in regions:
        rg.count_from_crossings = prop.get(rg.label)
    rc = counts[labels]
    todo = np.argwhere((rc != grid["n_unstable"]) & ~failed & (rc >= 0))
    rechecked, certified_cells = _recheck(fam, grid, xs, ys, todo, rc, N, M)
    dis = (rc != grid["n_unstable"]) & ~failed
    known = counts >= 0
    diag = dict(regions=nreg, region_counts=[int(c) for c in counts],
                regions_certified=int(sum(r.certified for r in regions)),
                region_crossing_inconsistencies=int(np.sum(between & known[la] & known[lb]
                                                           & (counts[lb] - counts[la] != jp))),
                unseparated_crossings=int(np.sum(~between & (jp != 0))),
                cells_rechecked=rechecked, cells_certified=certified_cells,
                count_agreement=float(1.0 - dis.sum() / max(1, (~failed).sum())),
                disagreements=int(dis.sum()),
                disagreement_cells=[(int(i), int(j)) for j, i in np.argwhere(dis)[:100]],
                max_disagreement_distance=float(dist[dis].max()) if dis.any() else 0.0,
                notes=sorted(notes))
    return regions, labels, dist, diag
