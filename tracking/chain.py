"""Finite Markov chains: 3x3-stencil sparse transition matrices, m-step
propagation and first-entry (taboo) probabilities into a *set* of states.

Notation: ``P[i, j] = Pr(X_{n+1} = j | X_n = i)`` (row-stochastic), a
distribution is a row vector ``pi`` with ``pi_{n+1} = pi_n P``, computed as the
sparse mat-vec ``P^T pi`` (never a dense matrix power).

First entry into a set ``A`` (Kemeny & Snell, "Finite Markov Chains", taboo
probabilities ``_A P^n``): ``f_0 = pi_0(A)``; the mass outside ``A`` is
propagated with the mass that has entered removed at every step,

    q_0 = pi_0 restricted to not-A,
    q_n = (q_{n-1} P) restricted to not-A,   f_n = (q_{n-1} P)(A),

so ``f_n = Pr(T_A = n)`` with ``T_A = min{n >= 0 : X_n in A}``. Summing the
per-state first-passage probabilities over the states of ``A`` (what PyDTMC's
``first_passage_probabilities`` does for a list of targets) is wrong: a path
that visits two states of ``A`` is counted twice and a path that enters ``A``
at one state and later reaches another is counted again at the later time.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

# neighbour k = (dr + 1) * 3 + (dc + 1) for dr, dc in {-1, 0, 1}; k = 4 is "stay"
STENCIL_DR = np.repeat(np.arange(-1, 2), 3)
STENCIL_DC = np.tile(np.arange(-1, 2), 3)


def stencil_valid(rows: int, cols: int, blocked: np.ndarray | None = None) -> np.ndarray:
    """(rows, cols, 9) bool: neighbour k of cell (r, c) is inside the grid and not blocked.

    "Stay" (k = 4) is always valid, so every row keeps some mass.
    """
    valid = np.zeros((rows, cols, 9), dtype=bool)
    free = np.ones((rows + 2, cols + 2), dtype=bool)
    free[0, :] = free[-1, :] = free[:, 0] = free[:, -1] = False
    if blocked is not None:
        free[1:-1, 1:-1] &= ~np.asarray(blocked, dtype=bool)
    for k in range(9):
        dr, dc = STENCIL_DR[k], STENCIL_DC[k]
        valid[..., k] = free[1 + dr: 1 + dr + rows, 1 + dc: 1 + dc + cols]
    valid[..., 4] = True
    return valid


@lru_cache(maxsize=64)
def _stencil_structure(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                       np.ndarray]:
    """CSR structure of ``P^T`` for a rows x cols stencil: 9 slots per target row.

    Slot k of target t holds the source ``s = t - offset_k`` (the neighbour that
    moves *into* t with offset k); slots whose source is outside the grid point
    at t itself and carry zero weight.
    """
    r, c = np.mgrid[0:rows, 0:cols]
    sr = r.ravel()[:, None] - STENCIL_DR[None, :]
    sc = c.ravel()[:, None] - STENCIL_DC[None, :]
    valid = (sr >= 0) & (sr < rows) & (sc >= 0) & (sc < cols)
    t = np.arange(rows * cols)[:, None]
    src = np.where(valid, sr * cols + sc, t)
    gather = (src * 9 + np.arange(9)[None, :]).ravel()
    indptr = np.arange(0, 9 * rows * cols + 1, 9)
    return src.ravel().astype(np.int32), indptr.astype(np.int32), gather, valid.ravel()


def stencil_to_transpose(weights: np.ndarray) -> sp.csr_matrix:
    """Sparse ``P^T`` (N, N), N = rows * cols, from row-normalised stencil weights.

    ``weights[r, c, k]`` is the probability of moving from cell (r, c) to its
    neighbour k (zero where the neighbour is outside the grid); rows of the
    stencil must sum to one. States are flattened row-major: ``s = r * cols + c``.
    The sparsity structure (9 slots per row) is cached per grid shape, so only
    the data array is built per call.
    """
    rows, cols, _ = weights.shape
    indices, indptr, gather, valid = _stencil_structure(rows, cols)
    data = np.asarray(weights, dtype=float).reshape(-1)[gather] * valid
    n = rows * cols
    return sp.csr_matrix((data, indices, indptr), shape=(n, n))


def propagate(PT: sp.spmatrix, pi0: np.ndarray, steps: int) -> np.ndarray:
    """(steps + 1, N) distributions ``pi_n = pi_0 P^n`` by repeated ``P^T pi``."""
    if steps < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    out = np.empty((steps + 1, len(pi0)))
    out[0] = pi0
    for n in range(steps):
        out[n + 1] = PT @ out[n]
    return out


def first_entry_pmf(P: np.ndarray | sp.spmatrix, pi0: np.ndarray, target: np.ndarray,
                    steps: int, transposed: bool = False) -> np.ndarray:
    """Probability that the chain first enters the set ``target`` at step n, n = 0..steps.

    Parameters
    ----------
    P: (N, N) row-stochastic transition matrix (dense or sparse), or ``P^T``
        if ``transposed``.
    pi0: (N,) initial distribution.
    target: (N,) bool set ``A``, or (steps + 1, N) bool for a set that changes
        with time (e.g. the cells a moving robot sweeps): entry at step n means
        being in ``A_n`` at step n and in no ``A_m`` at step m < n.
    steps: horizon (steps, >= 0).

    Returns
    -------
    (steps + 1,) pmf ``f_n``; ``1 - f.sum()`` is the probability of no entry
    within the horizon. See the module docstring for the recursion.
    """
    if steps < 0:
        raise ValueError(f"steps must be >= 0, got {steps}")
    PT = sp.csr_matrix(P) if transposed else sp.csr_matrix(P).T.tocsr()
    A = np.asarray(target, dtype=bool)
    if A.ndim == 1:
        A = np.broadcast_to(A, (steps + 1, len(A)))
    if A.shape != (steps + 1, PT.shape[0]):
        raise ValueError(f"target must have shape ({PT.shape[0]},) or "
                         f"({steps + 1}, {PT.shape[0]}), got {np.shape(target)}")
    q = np.asarray(pi0, dtype=float).copy()
    f = np.zeros(steps + 1)
    f[0] = q[A[0]].sum()
    q[A[0]] = 0.0
    for n in range(1, steps + 1):
        q = PT @ q
        f[n] = q[A[n]].sum()
        q[A[n]] = 0.0
    return f


def expected_first_entry_steps(P: np.ndarray | sp.spmatrix, pi0: np.ndarray,
                               target: np.ndarray) -> float:
    """Exact ``E[T_A]`` (steps) for a fixed set ``A``, infinite horizon.

    Solves ``(I - Q) h = 1`` on the states outside ``A`` from which ``A`` is
    reached with probability one (``Q`` = ``P`` restricted to them); ``h = 0`` on
    ``A``. Returns ``inf`` when ``pi0`` puts mass on a state that can avoid ``A``
    forever.
    """
    P = sp.csr_matrix(P, dtype=float)
    n = P.shape[0]
    A = np.asarray(target, dtype=bool)
    pi0 = np.asarray(pi0, dtype=float)
    if A.shape != (n,) or pi0.shape != (n,):
        raise ValueError(f"target and pi0 must have shape ({n},), got {A.shape}, {pi0.shape}")
    # states that can reach A at all: fixed point of can |= (P can > 0)
    can = A.copy()
    while True:
        nxt = can | (P @ can.astype(float) > 0)
        if np.array_equal(nxt, can):
            break
        can = nxt
    # states outside A that can reach a state that cannot reach A (avoiding A): infinite
    inf_set = ~can
    while True:
        nxt = inf_set | (~A & (P @ inf_set.astype(float) > 0))
        if np.array_equal(nxt, inf_set):
            break
        inf_set = nxt
    if np.any(pi0[inf_set] > 0):
        return float("inf")
    fin = ~A & ~inf_set
    h = np.zeros(n)
    if fin.any():
        Q = P[fin][:, fin]
        h[fin] = spsolve(sp.identity(int(fin.sum()), format="csc") - Q.tocsc(),
                         np.ones(int(fin.sum())))
    return float(pi0 @ h)
