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
import os
import secrets
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

ENV = "QUADSITL_PAIR_TOKEN"
CHALLENGE_BYTES = 16
MAX_TOKEN_FILE = 4096  # a token is a line; a bigger file is not one
OPEN = "pairing open (no token): the first firmware to say hello is served"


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

    token: bytes
    source: str  # where it came from, for the log (never the token itself)

    def sim_proof(self, fw_challenge: bytes, sim_challenge: bytes, nonce: int) -> bytes:
        return self._mac(b"sim", fw_challenge, sim_challenge, nonce.to_bytes(4, "little"))

    def fw_proof(self, sim_challenge: bytes, fw_challenge: bytes) -> bytes:
        return self._mac(b"fw", sim_challenge, fw_challenge)

    def _mac(self, *parts: bytes) -> bytes:
        return hmac.new(self.token, b"|".join(parts), hashlib.sha256).digest()[:CHALLENGE_BYTES]

    @staticmethod
    def matches(proof: bytes, expected: bytes) -> bool:
        return hmac.compare_digest(proof, expected)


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
