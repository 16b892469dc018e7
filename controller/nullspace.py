"""A null-space basis G_a^perp of the allocation matrix that is continuous from tick to tick.

(4.44)-(4.45) add G_a^perp rho to the least-squares forces. The degrees of
freedom rho are optimized only every N ticks and filtered in between (Section
4.3), so they are meaningful only if the basis they multiply does not jump. An
SVD basis of the nine-dimensional null space is unique only up to a 9 x 9
orthogonal matrix, and LAPACK may return a different one (sign flips,
rotations) for neighbouring q_b. Each new basis is therefore turned into the
one closest to the previous basis (orthogonal Procrustes):

    Q = argmin_{Q^T Q = I} ||N_new Q - N_prev||_F = U W^T,
    with N_new^T N_prev = U S W^T,                              (Procrustes)

so that N_k^T N_(k-1) = W S W^T is symmetric positive semi-definite and close
to I when the null space moves little. The aligned basis spans the same space
(G_a N = 0, N^T N = I unchanged).
"""

from __future__ import annotations

import numpy as np


def procrustes_rotation(N_new: np.ndarray, N_prev: np.ndarray) -> np.ndarray:
    """The orthogonal Q (k, k) that minimises ||N_new Q - N_prev||_F, for N_new, N_prev (n, k)."""
    U, _, Wt = np.linalg.svd(N_new.T @ N_prev)
    return U @ Wt


def align(N_new: np.ndarray, N_prev: np.ndarray) -> np.ndarray:
    """N_new Q with Q = ``procrustes_rotation(N_new, N_prev)``: same span, closest to N_prev."""
    return N_new @ procrustes_rotation(N_new, N_prev)


class ContinuousNullSpace:
    """Tracks an orthonormal null-space basis along a sequence of allocation matrices.

    ``update(N_raw)`` takes any orthonormal basis of the current null space (for
    instance ``allocation_matrix.Decomposition.null_basis()``) and returns it
    aligned with the basis returned by the previous call. The first call after
    ``reset`` aligns with ``reference`` if one was given (so that rho has the
    same meaning whatever q_b the run starts at), else returns ``N_raw`` as is.
    """

    def __init__(self, reference: np.ndarray | None = None):
        self._reference = None if reference is None else np.array(reference, dtype=float)
        self._prev: np.ndarray | None = None

    def reset(self) -> None:
        self._prev = None

    @property
    def basis(self) -> np.ndarray | None:
        """The basis returned by the last ``update`` (None before the first)."""
        return self._prev

    def update(self, N_raw: np.ndarray) -> np.ndarray:
        previous = self._prev if self._prev is not None else self._reference
        N = N_raw if previous is None else align(N_raw, previous)
        self._prev = N
        return N
