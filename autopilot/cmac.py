"""The CMAC fuzzy approximator of Section 4.1, eqs. (8)-(13).

m layers of cells, layer j displaced by (j * d_i mod m) / m of a cell along input i (Albus's
displacement vector; d_i = 1 for every input gives plain diagonal offsets). An input activates one cell
per layer; h in [0, 1) is its position inside that cell, the spline (8) s = h^2 - 2h^3 + h^4, the fuzzy AND
(9)-(10) the product of 16 s over the inputs, and the output (11) the normalised weighted sum.

Cells live in a bounded hash table: a cell gets a slot only when it is first activated. Each slot keeps a
64-bit fingerprint of its cell; a different cell that lands on a taken slot shares its weights (the
classic CMAC trade-off) and marks the slot as shared: `collisions` counts such slots. Every slot holds a
control weight w and an alternate weight p (for the alternate-weights law).

The kernels are compiled with numba (the controller runs thousands of times per simulated minute); they
are plain, deterministic float code.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_M32 = np.uint64(0xFFFFFFFF)
# odd multipliers of a 32-bit multiplicative hash: cheap on an MCU with a 32-bit multiply-accumulate and
# the same on every platform (Python's own hash of a tuple is not what the firmware will compute)
HASH_PRIMES = np.array(
    [0x9E3779B1, 0x85EBCA77, 0xC2B2AE3D, 0x27D4EB2F, 0x165667B1, 0xD3A2646D, 0xFD7046C5], dtype=np.uint64
)


def spline(h: float) -> float:
    """Eq. (8): h^2 - 2h^3 + h^4 = h^2 (1 - h)^2, peak 1/16 at h = 1/2."""
    a = h * (1.0 - h)
    return a * a


@njit(cache=True)
def hash_seed(j: int) -> np.uint64:
    """The hash of layer j before its cells' indices are mixed in (the cell hash: this, then `hash_mix`
    of each input's cell index, then the slot is the hash modulo the table size)."""
    return np.uint64((j + 1) * 0x01000193) & _M32


@njit(cache=True)
def hash_mix(h: np.uint64, c: np.int64, i: int) -> np.uint64:
    """The hash h with the cell index c of input i mixed in."""
    cu = np.uint64(c & np.int64(0xFFFFFFFF))
    h = (h ^ ((cu * HASH_PRIMES[i % 7]) & _M32)) & _M32
    return np.uint64(((h ^ (h >> np.uint64(15))) * np.uint64(0x2C1B3C6D)) & _M32)


@njit(cache=True)
def activate_cells(
    q: np.ndarray, inv_w: np.ndarray, offsets: np.ndarray, tags: np.ndarray, shared: np.ndarray,
    alloc: np.ndarray, n_alloc: int, slots: np.ndarray, gam: np.ndarray,
) -> int:
    """Fill slots[j], gam[j] (normalised) for every layer; allocate new cells; return the new n_alloc."""
    layers = offsets.shape[0]
    n = q.shape[0]
    size = np.uint64(tags.shape[0])
    total = 0.0
    for j in range(layers):
        g = 1.0
        h = hash_seed(j)
        fp = np.uint64(0xCBF29CE484222325) ^ np.uint64(j)
        for i in range(n):
            s = q[i] * inv_w[i] + offsets[j, i]
            c = np.floor(s)
            x = s - c
            a = x * (1.0 - x)
            g *= 16.0 * a * a
            ci = np.int64(c)
            h = hash_mix(h, ci, i)
            fp = (fp ^ np.uint64(ci & np.int64(0xFFFFFFFF))) * np.uint64(0x100000001B3)
        fp = fp | np.uint64(1)  # 0 marks an empty slot
        slot = np.int64(h % size)
        tag = tags[slot]
        if tag == 0:
            tags[slot] = fp
            alloc[n_alloc] = slot
            n_alloc += 1
        elif tag != fp:
            shared[slot] = 1
        slots[j] = slot
        gam[j] = g
        total += g
    if total > 1e-300:
        for j in range(layers):
            gam[j] /= total
    else:  # every layer exactly on a cell edge: equal shares
        for j in range(layers):
            gam[j] = 1.0 / layers
    return n_alloc


@njit(cache=True)
def weighted_sum(v: np.ndarray, slots: np.ndarray, gam: np.ndarray) -> float:
    acc = 0.0
    for j in range(slots.shape[0]):
        acc += gam[j] * v[slots[j]]
    return acc


@njit(cache=True)
def max_abs_allocated(v: np.ndarray, alloc: np.ndarray, n_alloc: int) -> float:
    m = 0.0
    for k in range(n_alloc):
        a = abs(v[alloc[k]])
        if a > m:
            m = a
    return m


class Cmac:
    """One approximator: c = Gamma(q) w for one control channel."""

    def __init__(
        self,
        widths: tuple[float, ...],
        layers: int = 10,
        table_size: int = 2048,
        displacement: tuple[int, ...] = (1, 3, 7, 9, 11, 13),
    ) -> None:
        if layers < 1:
            raise ValueError("a CMAC needs at least one layer")
        if table_size < layers:
            raise ValueError("the hash table must hold at least one cell per layer")
        if any(not (w > 0.0) for w in widths):
            raise ValueError(f"cell widths must be positive, got {widths}")
        if len(displacement) < len(widths):
            raise ValueError("need one displacement entry per input")
        n = len(widths)
        self.layers = layers
        self.size = table_size
        self.inv_w = np.array([1.0 / w for w in widths])
        self.offsets = np.array(
            [[((j * displacement[i]) % layers) / layers for i in range(n)] for j in range(layers)]
        )
        self.w = np.zeros(table_size)
        self.p = np.zeros(table_size)
        self.tags = np.zeros(table_size, dtype=np.uint64)
        self.shared = np.zeros(table_size, dtype=np.uint8)
        self.alloc = np.zeros(table_size, dtype=np.int64)
        self._n = np.zeros(1, dtype=np.int64)  # slots allocated (an array: a bank shares it, see `share`)
        self.slots = np.zeros(layers, dtype=np.int64)
        self.gam = np.zeros(layers)
        self._q = np.zeros(n)

    def share(self, w: np.ndarray, p: np.ndarray, tags: np.ndarray, shared: np.ndarray, alloc: np.ndarray,
              n: np.ndarray) -> None:
        """Keep the tables in the given arrays (rows of a `CmacBank`'s, the allocation count a one-element
        view): the bank's compiled step and this object then read and write the same weights."""
        self.w, self.p, self.tags, self.shared, self.alloc, self._n = w, p, tags, shared, alloc, n

    @property
    def n_alloc(self) -> int:
        return int(self._n[0])

    @n_alloc.setter
    def n_alloc(self, n: int) -> None:
        self._n[0] = n

    @property
    def cells_used(self) -> int:
        return self.n_alloc

    @property
    def collisions(self) -> int:
        """Slots shared by more than one cell."""
        return int(self.shared.sum())

    @property
    def allocated(self) -> np.ndarray:
        return self.alloc[: self.n_alloc]

    def activate(self, q: list[float] | tuple[float, ...] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Slots of the m activated cells and their normalised basis Gamma_j (views, reused per call)."""
        self._q[:] = q
        self.n_alloc = activate_cells(
            self._q, self.inv_w, self.offsets, self.tags, self.shared, self.alloc, self.n_alloc,
            self.slots, self.gam,
        )
        return self.slots, self.gam

    def output(self, slots: np.ndarray, gam: np.ndarray) -> float:
        return float(weighted_sum(self.w, slots, gam))

    def alt_output(self, slots: np.ndarray, gam: np.ndarray) -> float:
        return float(weighted_sum(self.p, slots, gam))

    def __call__(self, q: list[float] | tuple[float, ...] | np.ndarray) -> float:
        return self.output(*self.activate(q))

    def p_bar(self) -> float:
        return float(self.p[self.allocated].mean()) if self.n_alloc else 0.0

    def max_abs_w(self) -> float:
        return float(max_abs_allocated(self.w, self.alloc, self.n_alloc))

    def max_abs_p(self) -> float:
        return float(max_abs_allocated(self.p, self.alloc, self.n_alloc))
