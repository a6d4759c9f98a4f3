"""The sensors' noise: standard normals from seeded generators, drawn in blocks so that a compiled sample
reads them from an array, and the same seed gives the same noise however the samples are grouped."""

from __future__ import annotations

import numpy as np

SeedLike = int | np.random.SeedSequence


class NormalStream:
    """Standard normals drawn in blocks from a seeded Generator and handed out one at a time, in order.
    A compiled sample path reads them from `buf` at the index `take` gives."""

    __slots__ = ("_block", "_i", "_rng", "buf")

    def __init__(self, seed: SeedLike, block: int = 4096) -> None:
        if block < 1:
            raise ValueError(f"a noise block holds at least one normal, got {block}")
        self._rng = np.random.default_rng(seed)
        self._block = block
        self.buf = np.zeros(0)
        self._i = 0

    def take(self, n: int) -> int:
        """Where in `buf` the next n normals are (the rest of the block, then a new one, when it runs out)."""
        i = self._i
        if i + n > self.buf.shape[0]:
            i = self.reserve(n)
        self._i = i + n
        return i

    def reserve(self, n: int) -> int:
        """Where in `buf` the next n normals are, none of them taken yet: a compiled window that may take
        up to n reads them there, then `skip`s what it took. The values come in the same order either way."""
        i = self._i
        while i + n > self.buf.shape[0]:
            self.buf = np.concatenate((self.buf[i:], self._rng.standard_normal(self._block)))
            i = 0
        self._i = i
        return i

    def skip(self, n: int) -> None:
        """Take n normals after `reserve` has made room for them."""
        if not 0 <= n <= self.buf.shape[0] - self._i:
            raise ValueError(f"skip {n} normals: {self.buf.shape[0] - self._i} are reserved")
        self._i += n

    def __call__(self) -> float:
        i = self._i
        if i >= self.buf.shape[0]:
            self.buf = self._rng.standard_normal(self._block)
            i = 0
        self._i = i + 1
        return float(self.buf[i])

    def three(self) -> tuple[float, float, float]:
        i = self.take(3)
        b = self.buf
        return float(b[i]), float(b[i + 1]), float(b[i + 2])


def spawn_seeds(seed: SeedLike, n: int) -> list[np.random.SeedSequence]:
    """n independent seeds from one: a part's draws (its bias, its noise) do not share a stream."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return ss.spawn(n)
