"""The Linde–Buzo–Gray (LBG) codebook: binary splitting with Lloyd refinement.

No maintained package implements LBG, so it is written here (Linde, Buzo and Gray, "An
algorithm for vector quantizer design", IEEE Trans. Commun. 28(1), 1980):

1. Start from one code vector, the centroid of all training vectors.
2. Split a code vector c in two, ``c + ε σ g`` and ``c − ε σ g``, with ``g ~ N(0, I)`` drawn
   from a seeded generator and σ the per-feature standard deviation of the vectors in c's
   cell (additive: the multiplicative ``c (1 ± ε)`` cannot split a code vector at or near
   0, which is where z-scored features put most of them).
3. Refine the whole codebook with Lloyd's algorithm (assign every vector to its nearest
   code vector, move each code vector to its cell's centroid) until no vector changes cell.
4. Repeat from 2 until the codebook has the requested size.

The codebook grows one split at a time, and the cell split is the one with the largest
total distortion. For a power-of-two size the classic rounds (every cell split in turn)
also grow the codebook one split per cell, but splitting where the distortion is makes
any size reachable (not only powers of two) and never splits a cell that holds one tight
cluster while another holds two: well-separated clusters are recovered exactly, which
splitting every cell does not guarantee.

Distortion is the mean squared Euclidean distance from each vector to its code vector.
Lloyd's steps never raise it, and an emptied cell is re-seeded on the vector farthest
from its code vector, which lowers it. A ± split can (rarely, for a cell far tighter than
ε σ along g) end above the distortion before it; the split is then redone as ``c`` and
``c + ε σ g``, from which Lloyd's steps cannot rise, so the distortion never rises from one
codebook size to the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Codebook:
    """A trained codebook.

    codes : array, shape (size, n_features)
        The code vectors; symbol k is ``codes[k]``.
    distortion : tuple of float, length size
        Mean squared distortion after refining the codebook at each size 1, 2, ..., size;
        non-increasing.
    """

    codes: FloatArray
    distortion: tuple[float, ...]

    @property
    def size(self) -> int:
        return int(self.codes.shape[0])

    def quantise(self, vectors: FloatArray) -> tuple[IntArray, FloatArray]:
        """Nearest code vector of each vector: (symbols, shape (n,); squared distances, shape (n,))."""
        return quantise(vectors, self.codes)


def quantise(vectors: FloatArray, codes: FloatArray) -> tuple[IntArray, FloatArray]:
    """Nearest code vector (the lowest index among equally near ones) of each vector.

    Parameters
    ----------
    vectors : array, shape (n, n_features)
    codes : array, shape (size, n_features)

    Returns
    -------
    symbols : array of int, shape (n,)
    sq_dist : array, shape (n,)
        Squared Euclidean distance to that code vector.
    """
    diff = vectors[:, None, :] - codes[None, :, :]                     # (n, size, d)
    d2 = np.einsum("nkd,nkd->nk", diff, diff)                           # (n, size)
    symbols = np.argmin(d2, axis=1)
    return symbols.astype(np.int64), d2[np.arange(d2.shape[0]), symbols]


def lloyd(vectors: FloatArray, codes: FloatArray, *, max_iter: int
          ) -> tuple[FloatArray, IntArray, FloatArray]:
    """Lloyd refinement from ``codes``: (codes, symbols, squared distances) at the end.

    Stops when no vector changes cell (a fixed point) or after ``max_iter`` passes. A code
    vector left with an empty cell moves onto the vector farthest from its own code vector.
    """
    codes = codes.copy()
    size = codes.shape[0]
    symbols, d2 = quantise(vectors, codes)
    for _ in range(max_iter):
        counts = np.bincount(symbols, minlength=size)
        sums = np.zeros_like(codes)
        np.add.at(sums, symbols, vectors)
        filled = counts > 0
        codes[filled] = sums[filled] / counts[filled, None]
        far = d2.copy()
        for k in np.flatnonzero(~filled):
            i = int(np.argmax(far))
            if far[i] <= 0.0:  # every vector sits on a code vector: nothing to re-seed
                break
            codes[k] = vectors[i]
            far[i] = 0.0
        new_symbols, d2 = quantise(vectors, codes)
        if np.array_equal(new_symbols, symbols) and filled.all():
            break
        symbols = new_symbols
    return codes, symbols, d2


def train_lbg(vectors: FloatArray, size: int, *, epsilon: float, rng: np.random.Generator,
              max_lloyd_iter: int = 100) -> Codebook:
    """Train an LBG codebook of ``size`` code vectors on ``vectors``, shape (n, n_features).

    ``rng`` draws the split directions; the same generator state gives the same codebook.
    If the vectors have fewer distinct values than ``size``, the codebook is completed with
    copies of existing code vectors (their symbols are never emitted).
    """
    x = np.asarray(vectors, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] < 1:
        raise ValueError(f"LBG needs vectors of shape (n >= 1, n_features), got {x.shape}")
    if size < 1:
        raise ValueError(f"codebook size must be >= 1, got {size}")
    if not np.all(np.isfinite(x)):
        raise ValueError("LBG vectors contain NaN or inf")
    codes = x.mean(axis=0, keepdims=True)                               # (1, d)
    symbols, d2 = quantise(x, codes)
    history = [float(d2.mean())]
    while codes.shape[0] < size:
        cell_distortion = np.bincount(symbols, weights=d2, minlength=codes.shape[0])
        k = int(np.argmax(cell_distortion))
        if cell_distortion[k] <= 0.0:  # every vector is represented exactly
            codes = np.concatenate([codes, np.repeat(codes[:1], size - codes.shape[0], axis=0)])
            history.extend([history[-1]] * (size - len(history)))
            break
        members = x[symbols == k]
        delta = epsilon * members.std(axis=0) * rng.standard_normal(x.shape[1])
        split = np.concatenate([codes[:k], codes[k:k + 1] + delta, codes[k:k + 1] - delta,
                                codes[k + 1:]])
        new_codes, new_symbols, new_d2 = lloyd(x, split, max_iter=max_lloyd_iter)
        if float(new_d2.mean()) > history[-1]:
            keep = np.concatenate([codes[:k + 1], codes[k:k + 1] + delta, codes[k + 1:]])
            new_codes, new_symbols, new_d2 = lloyd(x, keep, max_iter=max_lloyd_iter)
        codes, symbols, d2 = new_codes, new_symbols, new_d2
        history.append(float(d2.mean()))
    return Codebook(codes=codes, distortion=tuple(history))
