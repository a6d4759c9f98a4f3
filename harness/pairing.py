"""The lockstep's pairing: the sim serves only a firmware that proves it holds the run's token, and a
firmware with a token serves only a sim that proves the same.

Without it, whoever says hello to the sim's harness port first (before the real firmware, or while it is
stopped) becomes the sim's firmware. The launcher starts both ends, so it gives both a secret the
stranger does not have (`QUADSITL_PAIR_TOKEN` in their environment, drawn per run by `quadsitl up` and
`fly`); a person starting them by hand gives both the same `--pair-file`. Each end proves the token by
answering the other's fresh random challenge with an HMAC-SHA256 of it (QS_HARNESS_PAIR): the token
never crosses the wire, and an answer seen once is useless for the next challenge. Two ends started
without a token pair openly, as before, and both say so.
"""

from __future__ import annotations

import hashlib
import hmac
import logging
import os
import secrets
import stat
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mavdialect import mavlink

ENV = "QUADSITL_PAIR_TOKEN"
CHALLENGE_BYTES = 16
MAX_TOKEN_FILE = 4096  # a token is a line; a bigger file is not one
PENDING = 16  # addresses the sim keeps a challenge open for at once: a flood of hellos cannot grow it
KEPT = 4  # challenges kept per asker: its hellos can queue while the other end is busy
Addr = tuple[str, int]


class PairingError(ValueError):
    """A token that cannot be used: said before anything flies."""


def new_token() -> str:
    """A token for one run of the launcher."""
    return secrets.token_hex(16)


def challenge() -> bytes:
    return secrets.token_bytes(CHALLENGE_BYTES)


@dataclass(frozen=True)
class Pairing:
    """A run's token and the proofs made with it. The sim's proof covers the firmware's challenge, its own
    and the run's nonce; the firmware's covers both challenges: neither can stand for the other."""

    token: bytes = field(repr=False)  # (a repr in a log or a traceback does not show it)
    source: str = ""  # where it came from, for the log (never the token itself)

    def sim_proof(self, fw_challenge: bytes, sim_challenge: bytes, nonce: int) -> bytes:
        return self._mac(b"sim", fw_challenge, sim_challenge, nonce.to_bytes(4, "little"))

    def fw_proof(self, sim_challenge: bytes, fw_challenge: bytes) -> bytes:
        return self._mac(b"fw", sim_challenge, fw_challenge)

    def _mac(self, *parts: bytes) -> bytes:
        return hmac.new(self.token, b"|".join(parts), hashlib.sha256).digest()[:CHALLENGE_BYTES]

    @staticmethod
    def matches(proof: bytes, expected: bytes) -> bool:
        return hmac.compare_digest(proof, expected)


def pair_message(stage: int, nonce: int, chal: bytes, proof: bytes) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_qs_harness_pair_message(stage, nonce, list(chal), list(proof))


def is_pair_step(m: Any) -> bool:
    """A pymavlink QS_HARNESS_PAIR (the harness codec's own messages have no get_type)."""
    return hasattr(m, "get_type") and m.get_type() == "QS_HARNESS_PAIR"


def said(pairing: Pairing | None, served: str) -> str:
    """How an end pairs, for its first line; `served`: who an open end serves."""
    return f"pairing open (no token): {served}" if pairing is None else f"pairing by token ({pairing.source})"


@dataclass
class SimSide:
    """The sim's challenges: one answered for each firmware that says hello, kept until it proves the
    token (at most PENDING askers, KEPT challenges each)."""

    pairing: Pairing
    nonce: int
    pending: dict[Addr, deque[tuple[bytes, bytes]]] = field(default_factory=dict)

    def hello(self, addr: Addr, theirs: bytes) -> tuple[bytes, bytes]:
        """A hello's challenge: the sim's challenge and its proof, to send back."""
        mine = challenge()
        sent = self.pending.pop(addr, None) or deque(maxlen=KEPT)
        if len(self.pending) >= PENDING:
            self.pending.pop(next(iter(self.pending)))  # the oldest asker goes
        sent.append((theirs, mine))
        self.pending[addr] = sent  # (last in the order: the newest asker)
        return mine, self.pairing.sim_proof(theirs, mine, self.nonce)

    def proves(self, addr: Addr, proof: bytes) -> bool | None:
        """Whether an answer proves the token against a challenge sent to `addr`; None if none is open
        there (a late answer of a firmware already served, when it is the one served)."""
        sent = self.pending.get(addr)
        if not sent:
            return None
        if any(Pairing.matches(proof, self.pairing.fw_proof(mine, theirs)) for theirs, mine in sent):
            del self.pending[addr]
            return True
        return False


@dataclass
class FirmwareSide:
    """The firmware's hellos and the run whose sim proved the token."""

    pairing: Pairing
    challenges: deque[bytes] = field(default_factory=lambda: deque(maxlen=KEPT))
    proven: int | None = None  # the nonce of the run whose sim proved the token

    def hello(self) -> bytes:
        mine = challenge()
        self.challenges.append(mine)
        return mine

    def answer(self, theirs: bytes, proof: bytes, nonce: int) -> bytes | None:
        """The proof to send if the sim's answers one of our hellos (its run is then served), else None."""
        for mine in self.challenges:
            if Pairing.matches(proof, self.pairing.sim_proof(mine, theirs, nonce)):
                self.proven = nonce
                return self.pairing.fw_proof(theirs, mine)
        return None


def load_said(pair_file: Path | None, log: logging.Logger) -> Pairing | None:
    """`load` for a process: its warnings logged; PairingError (logged as an error) for a bad file."""
    try:
        pairing, warnings = load(pair_file)
    except PairingError as e:
        log.error("%s", e)
        raise
    for w in warnings:
        log.warning("%s", w)
    return pairing


def load(pair_file: Path | None, env: Mapping[str, str] | None = None) -> tuple[Pairing | None, list[str]]:
    """The token from `--pair-file` (its first line), else from the environment; None: open. Also what
    to warn about (a file others can read). PairingError for a file that cannot be one."""
    env = os.environ if env is None else env
    warnings: list[str] = []
    if pair_file is not None:
        try:
            st = pair_file.stat()
            if not stat.S_ISREG(st.st_mode):
                raise PairingError(f"pair file {pair_file}: not a regular file")
            if st.st_size > MAX_TOKEN_FILE:
                raise PairingError(f"pair file {pair_file}: {st.st_size} bytes; a token file holds one line "
                                   f"(at most {MAX_TOKEN_FILE} bytes)")
            with pair_file.open("rb") as f:
                raw = f.read(MAX_TOKEN_FILE + 1)
        except OSError as e:
            raise PairingError(f"pair file {pair_file}: {e.strerror or e}") from None
        lines = raw.splitlines()
        token = lines[0].strip() if lines else b""
        if not token:
            raise PairingError(f"pair file {pair_file}: its first line is empty")
        if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
            mode = stat.S_IMODE(st.st_mode)
            warnings.append(f"pair file {pair_file} is open to others (mode {mode:o}): chmod 600 it")
        return Pairing(token, f"file {pair_file}"), warnings
    value = env.get(ENV, "").strip()
    if value:
        return Pairing(value.encode(), f"${ENV}"), warnings
    return None, warnings
