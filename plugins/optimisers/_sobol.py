"""Scrambled Sobol' points: the ``bayes`` optimiser's initial design.

The points are those of SciPy's ``qmc.Sobol(d, scramble=True, seed=rng).random_base2(m)``, bit for
bit, and the caller's generator is left as SciPy leaves it (the tests compare both; SciPy 1.11 and
later: 1.10 scrambled from the caller's generator itself, not from a child of it). gaitlab makes
them itself for two reasons: importing ``scipy.stats`` takes over a second, a third of a short
run's start-up, for a few hundred integer operations; and a run's first policies then stay the
same whatever SciPy release is installed (a record is resumed and replayed by asking the optimiser
again).

Sobol' points as in Bratley and Fox (ACM TOMS 14(1), 1988) from the Joe-Kuo D(6) direction
numbers (Joe and Kuo, ACM TOMS 29(1), 2003; web.maths.unsw.edu.au/~fkuo/sobol), of which the
first MAX_DIMENSION are stored in ``sobol_directions.npz``, in 30 bits; scrambled by a random
lower-triangular linear matrix scramble and a random digital shift (Matousek, 1998), both drawn
from a child of the caller's generator.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

BITS = 30
DIRECTIONS = Path(__file__).with_name("sobol_directions.npz")
MAX_DIMENSION = 1024


def scrambled_sobol(d: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """The first ``count`` points (count, d) in [0, 1) of a scrambled Sobol' sequence of 2**m
    points, ``2**m`` the least power of two not below ``count``; none (and nothing drawn) for 0."""
    if count <= 0:
        return np.empty((0, d))
    if d > MAX_DIMENSION:
        raise ValueError(f"a Sobol' design has at most {MAX_DIMENSION} dimensions, not {d}")
    n = 1 << int(np.ceil(np.log2(count)))
    child = rng.spawn(1)[0]  # the design's own stream (NumPy 1.25's spawn); the caller's is not drawn from
    directions, shift = _scrambled(_directions(d), child)
    # point k+1 is point k with the direction number of k's lowest zero bit XORed in (Gray code order)
    k = np.arange(n - 1)
    lowest_zero = np.log2(~k & (k + 1)).astype(int)
    steps = directions[:, lowest_zero].T
    points = np.vstack([shift[None, :], shift ^ np.bitwise_xor.accumulate(steps, axis=0)])
    return (points * 2.0 ** -BITS)[:count]


@lru_cache(maxsize=8)
def _directions(d: int) -> np.ndarray:
    """Direction integers (d, BITS): column j holds v_j, the j-th direction number in BITS-bit
    fixed point (dimension 0 is the van der Corput sequence). Read-only: every design shares it."""
    with np.load(DIRECTIONS) as table:
        poly, start = table["poly"][:d].astype(np.int64), table["vinit"][:d].astype(np.int64)
    v = np.ones((d, BITS), dtype=np.int64)
    for dim in range(1, d):
        p = int(poly[dim])
        degree = p.bit_length() - 1
        v[dim, :degree] = start[dim, :degree]
        for j in range(degree, BITS):  # the recurrence of the dimension's primitive polynomial
            value = int(v[dim, j - degree])
            for i in range(degree):
                if (p >> (degree - 1 - i)) & 1:
                    value ^= int(v[dim, j - i - 1]) << (i + 1)
            v[dim, j] = value
    scaled: np.ndarray = v << (BITS - 1 - np.arange(BITS))
    scaled.flags.writeable = False
    return scaled


def _scrambled(directions: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The direction integers through each dimension's random lower-triangular bit matrix (unit
    diagonal), and the random digital shift, which is also the first point."""
    d = len(directions)
    weights = 1 << np.arange(BITS, dtype=np.int64)
    shift = rng.integers(2, size=(d, BITS), dtype=np.uint32).astype(np.int64) @ weights
    lower = np.tril(rng.integers(2, size=(d, BITS, BITS), dtype=np.uint32)).astype(np.int64)
    lower[:, np.arange(BITS), np.arange(BITS)] = 1
    # row r of the matrix, read with its column 0 as the highest bit, makes bit BITS-1-r of a
    # scrambled number: the parity of the bits it shares with the number
    row_bits = lower[:, :, ::-1]                                       # (d, r, bit)
    number_bits = (directions[:, :, None] >> np.arange(BITS)) & 1      # (d, j, bit)
    parity = np.einsum("drb,djb->djr", row_bits, number_bits) & 1
    scrambled: np.ndarray = (parity << (BITS - 1 - np.arange(BITS))).sum(axis=-1)
    return scrambled, shift
