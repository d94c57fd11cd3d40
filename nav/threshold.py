"""Threshold search: the widest-path midpoint between two cells.

Problem (source paper). For a threshold ``t`` let ``C_t`` be the cells with
potential ``U >= t`` (blocked cells excluded). Find the largest ``t*`` such that
the 8-connected component of ``C_t`` containing the start ``a`` also contains the
destination ``b``; the cell that completes the connection is the *midpoint*.
Diagonal steps need both orthogonal neighbours free (no corner cutting), so the
connectivity is that of the A* baseline.

This is the bottleneck (widest-path) problem: ``t*`` is the max over a-b paths of
the min of ``U`` on the path, and the midpoint is the saddle cell where that
minimum is attained -- the cell whose activation merges the cluster of ``a``
with that of ``b`` in a sweep of all cells in descending ``U``.

The paper sorts all cells (O(N log N)) and binary-searches ``t`` with a BFS per
step (O(N log N) more). We instead grow the two clusters at once, as a
*bidirectional maximin (bottleneck) Dijkstra*, i.e. a descending flood:

1. Mark ``a`` as cluster A, ``b`` as cluster B; push their free neighbours.
2. Pop the frontier cell ``x`` with the highest key; a cell's key is its
   bottleneck value ``beta(x) = min(U(x), beta(parent))``, the minimum of ``U`` on
   its flood-tree path from its seed; ``x`` joins its parent's side. Each cell also
   remembers where that minimum lies (its saddle).
3. If ``x`` touches a popped cell ``y`` of the other cluster, stop:
   ``t* = min(beta(x), beta(y))`` and the midpoint is the saddle of the smaller
   one. (Proof sketch: the tree paths give an a-b path whose minimum is that value,
   so ``t* >=`` it; keys are popped in descending order, so every cell of an a-b
   path with a higher minimum would have been popped before ``x``, and that path
   would have produced an A-B contact earlier.)
4. If the frontier empties first, ``a`` and ``b`` are not connected.

Each cell is pushed at most once (the first push has the highest key, as the
popped level only falls), so with a monotone bucket queue -- 2^19 buckets indexed
by the top bits of the float's order-preserving bit pattern (relative resolution
2^-10, about 0.1 %), LIFO within a bucket -- the search is O(V) for the V cells of
the two clusters above ``t*``: it never touches the rest of the map, needs no sort
and no repeated BFS, and the potential is evaluated only on the cells it touches
(the map-only term ``gamma / D`` comes from the precomputed
``InflatedMap.potential_distance``).
Every popped cell gets the search's id as *owner*; a child search ``within`` its
parent's id only enters cells whose owner id is at least the parent's -- exactly
the parent's cluster, because with leftmost-first recursion every search run
since the parent belongs to its subtree -- so restricting to the parent cluster
costs nothing, and deeper searches get cheaper. Per-cell search state is packed
in 20-byte records; only the buckets used are reset after a search. Each record
also keeps its flood-tree parent, so the widest path itself (a's tree path to the
contact, then b's) can be read off the two trees (``want_chain``): the region the
midpoint planner's "tree" refinement recurses in.

The pure NumPy fallback (no compiled extension) is the paper's method made
vectorised: sort the allowed cells by ``U`` once, binary-search the number of
top cells with ``scipy.ndimage.label`` (4-connected, which equals the
no-corner-cutting 8-connectivity for reachability); O(N log N).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from apfnav.nav.potential import D_MIN_CELLS, InflatedMap, potential

try:
    from apfnav.nav import _native
except ImportError:  # pragma: no cover
    _native = None

N_BUCKETS = 1 << 19


@dataclass
class SearchResult:
    """Outcome of one threshold search.

    Attributes
    ----------
    found : a and b are connected in the allowed free cells.
    midpoint : (col, row) of the saddle cell, or None (not found, or a and b adjacent).
    threshold : t*, the potential of the midpoint (nan when not found).
    visited : (V,) int64 flat indices (row * cols + col) of the cluster cells found
        (None from the compiled search unless ``return_visited=True``).
    n_visited : V.
    search_id : id to pass as ``within`` to restrict a child search to this cluster
        (compiled search only; None from the fallback, which uses ``visited``).
    chain : (L,) int32 flat indices of a route a..b through the midpoint inside the
        cluster (8-connected, no corner cutting, first a, last b; every cell has
        ``U >= t*`` up to the bucket resolution), when asked for with ``want_chain``
        and found (compiled search only): with ``shortest_route`` the shortest such
        route (integer 5-7 steps, a -> midpoint -> b), else the flood-tree paths.
    chain_first : index of the midpoint in ``chain`` (-1 when there is none).
    """

    found: bool
    midpoint: tuple[int, int] | None
    threshold: float
    visited: np.ndarray | None
    n_visited: int = 0
    search_id: int | None = None
    chain: np.ndarray | None = None
    chain_first: int = -1


class SearchWorkspace:
    """Scratch arrays of the compiled search, reused across searches on one shape.

    ``owner[i]`` is the id of the last search whose cluster took cell ``i``; a search
    ``within`` a parent id may only use cells with ``owner >= parent`` -- the parent's
    cluster, because with leftmost-first recursion every search run since the parent
    belongs to the parent's subtree and stays inside its cluster. No per-child pass
    over the parent's cells is needed.
    """

    def __init__(self, shape: tuple[int, int]) -> None:
        n = int(shape[0]) * int(shape[1])
        self.shape = (int(shape[0]), int(shape[1]))
        # packed per-cell records: (state, bottleneck, saddle, next in bucket, parent)
        self.records = np.zeros((n, 5), dtype=np.int32)
        self.chain = np.empty(n, dtype=np.int32)  # the route through the cluster
        self.owner = np.zeros(n, dtype=np.int32)
        # the bucket heads (-1 = empty), then the kernel's bitmap of the non-empty
        # buckets (N_BUCKETS / 64 + N_BUCKETS / 4096 64-bit words, zero)
        self.heads = np.full(N_BUCKETS + 2 * (N_BUCKETS // 64 + N_BUCKETS // 4096), -1,
                             dtype=np.int32)
        self.heads[N_BUCKETS:] = 0
        self.used = np.empty(n + 8, dtype=np.int32)  # buckets made non-empty
        self.visited = np.empty(n, dtype=np.int32)
        self.sid = 0

    def next_sid(self) -> int:
        self.sid += 1
        if self.sid >= (2**31 - 8) // 4:
            self.records[:, 0] = 0
            self.owner[:] = 0
            self.sid = 1
        return self.sid

    def reserve(self, n: int) -> int:
        """The first of ``n`` consecutive fresh search ids (for a compiled call that runs
        up to ``n`` searches); the caller reports the ids used with :meth:`mark_used`."""
        if self.sid + n + 1 >= (2**31 - 8) // 4:
            self.records[:, 0] = 0
            self.owner[:] = 0
            self.sid = 0
        return self.sid + 1

    def mark_used(self, sid0: int, n: int) -> None:
        """``n`` ids from ``sid0`` on were used by a compiled call."""
        self.sid = max(self.sid, sid0 + n - 1)

    def stamp(self, cells: np.ndarray) -> int:
        """Mark exactly ``cells`` (flat indices) as a cluster; returns its id for ``within``."""
        sid = self.next_sid()
        self.owner[cells] = sid
        return sid


def midpoint_search(field: InflatedMap, a: tuple[int, int], b: tuple[int, int], *,
                    g: float = 1.0, gamma: float = 1.0, d_min: float = D_MIN_CELLS,
                    region: np.ndarray | None = None, within: int | None = None,
                    workspace: SearchWorkspace | None = None, use_native: bool | None = None,
                    return_visited: bool = True, want_chain: bool = False,
                    shortest_route: bool = False, relax: float = 0.0) -> SearchResult:
    """Find the widest-path threshold ``t*`` and the midpoint between ``a`` and ``b``.

    Parameters
    ----------
    field : the inflated map (blocked cells, obstacle distance ``D`` =
        ``field.potential_distance``).
    a, b : distinct free cells (col, row).
    g, gamma : potential weights, ``U = g/|x-a| + g/|x-b| - gamma/max(D, d_min)``.
    region : optional flat indices of the cells the search may use (the parent
        cluster); ``a`` and ``b`` must be in it. None = every free cell.
    within : compiled search only: restrict to the cluster of the search with this
        ``search_id`` (same workspace, see :class:`SearchWorkspace`).
    workspace : scratch arrays for ``field.shape`` (created when None).
    return_visited : copy out the cluster cells (O(V)); the recursion does not need them.
    want_chain : also read the widest path off the flood trees (``SearchResult.chain``;
        compiled search only, ignored by the fallback).
    shortest_route : with ``want_chain``: the chain is the shortest route through the
        midpoint inside the cluster (two A* searches restricted to its cells) instead
        of the flood-tree paths.
    relax : with ``shortest_route``: the route may also use the cells down to
        ``t* - relax |t*|`` (0: only the cluster above ``t*``): the shortest route inside
        the connected level set ``{U >= t* - relax |t*|}`` (up to the bucket resolution),
        found by an A* over that level set after the contact, without flooding it (the
        same route as flooding it first; ``visited`` / ``n_visited`` hold the cells
        popped up to the contact).

    Returns
    -------
    SearchResult.
    """
    if g <= 0 or gamma < 0 or d_min <= 0:
        raise ValueError(f"need g > 0, gamma >= 0, d_min > 0; got g={g}, gamma={gamma}, "
                         f"d_min={d_min}")
    native = _native is not None if use_native is None else use_native
    if not native:
        if within is not None:
            raise ValueError("within= needs the compiled search; pass region= instead")
        return _search_numpy(field, a, b, g, gamma, d_min, region)
    rows, cols = field.shape
    ws = workspace if workspace is not None and workspace.shape == (rows, cols) \
        else SearchWorkspace((rows, cols))
    if region is not None:
        within = ws.stamp(region)
    within = -1 if within is None else int(within)
    sid = ws.next_sid()
    occ, dist, tiles, margin, cap = field.lazy_buffers()
    found, mid, tmin, nvis, nchain, first = _native.flood(
        field.blocked_u8, dist, rows, cols, ws.owner, within, ws.records, sid,
        ws.heads, ws.used, ws.visited, int(a[0]), int(a[1]), int(b[0]), int(b[1]),
        float(g), float(gamma), float(d_min), occ, tiles, margin, cap,
        ws.chain if want_chain else None, bool(shortest_route), float(relax))
    visited = ws.visited[:nvis].astype(np.int64) if return_visited else None
    if not found:
        return SearchResult(False, None, float("nan"), visited, nvis, sid)
    midpoint = None if mid < 0 else (mid % cols, mid // cols)
    chain = ws.chain[:nchain].copy() if want_chain else None
    return SearchResult(True, midpoint, float(tmin) if mid >= 0 else float("inf"), visited,
                        nvis, sid, chain, int(first))


def _search_numpy(field: InflatedMap, a, b, g, gamma, d_min, region) -> SearchResult:
    """Sort once + binary search over the number of top cells with 4-connected labels."""
    from scipy import ndimage

    rows, cols = field.shape
    u = potential(field, a, b, g=g, gamma=gamma, d_min=d_min).ravel()
    ia, ib = a[1] * cols + a[0], b[1] * cols + b[0]
    if region is not None:
        keep = np.zeros(rows * cols, dtype=bool)
        keep[region] = True
        u = np.where(keep, u, -np.inf)
    cand = np.flatnonzero(np.isfinite(u))  # allowed free cells except a, b
    order = cand[np.argsort(-u[cand], kind="stable")]
    order = np.concatenate([[ia, ib], order])
    four = ndimage.generate_binary_structure(2, 1)

    def labels_for(k: int) -> np.ndarray:
        mask = np.zeros(rows * cols, dtype=bool)
        mask[order[:k]] = True
        lab, _ = ndimage.label(mask.reshape(rows, cols), structure=four)
        return lab.ravel()

    lab = labels_for(len(order))
    if lab[ia] != lab[ib]:
        cl = np.flatnonzero(lab == lab[ia])
        return SearchResult(False, None, float("nan"), cl, len(cl))
    lo, hi = 2, len(order)  # smallest k with a, b connected lies in (lo, hi]
    while hi - lo > 1:
        k = (lo + hi) // 2
        lk = labels_for(k)
        if lk[ia] == lk[ib]:
            hi = k
        else:
            lo = k
    lab = labels_for(hi)
    cluster = np.flatnonzero(lab == lab[ia])
    if hi == 2:  # a and b adjacent
        return SearchResult(True, None, float("inf"), cluster, len(cluster))
    m = int(order[hi - 1])
    return SearchResult(True, (m % cols, m // cols), float(u[m]), cluster, len(cluster))
