"""Warp configurations written as in the paper.

``"PSx1"``, ``"PSx2"``, ``"PSx4"``, ``"Sx1,Tx1"``, ``"Tx1,Sx1"``, ``"Sx2,Tx2"``,
``"Tx2,Sx2"`` (order = order of prediction); compact forms ``"T2S2"`` and
``"PS4"`` are accepted too, and ``Y`` adds a yaw block (similarity family).

Block kinds: ``T`` translation (2 DoF), ``S`` scale (1 DoF), ``PS``
pseudo-similarity (3 DoF), ``Y`` yaw (1 DoF, the rotation part of a similarity).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import torch

from prgflow.errors import ConfigError


@dataclass(frozen=True)
class BlockKind:
    code: str
    n_params: int
    # which components of the output vector [s, tx, ty(, yaw)] this block determines
    components: tuple[int, ...]

    def increment_matrix(self, d: torch.Tensor) -> torch.Tensor:
        """``[B, n_params]`` increment -> ``[B, 3, 3]`` matrix (convention: prgflow.geometry.warps)."""
        b = d.shape[0]
        m = torch.eye(3, dtype=d.dtype, device=d.device).expand(b, 3, 3).clone()
        if self.code == "T":
            m[:, 0, 2], m[:, 1, 2] = d[:, 0], d[:, 1]
        elif self.code == "S":
            m[:, 0, 0] = m[:, 1, 1] = 1 + d[:, 0]
        elif self.code == "PS":
            m[:, 0, 0] = m[:, 1, 1] = 1 + d[:, 0]
            m[:, 0, 2], m[:, 1, 2] = d[:, 1], d[:, 2]
        else:  # "Y": in-plane rotation by d radians
            c, s = torch.cos(d[:, 0]), torch.sin(d[:, 0])
            m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = c, -s, s, c
        return m


BLOCK_KINDS = {
    "T": BlockKind("T", 2, (1, 2)),
    "S": BlockKind("S", 1, (0,)),
    "PS": BlockKind("PS", 3, (0, 1, 2)),
    "Y": BlockKind("Y", 1, (3,)),
}

_TOKEN = re.compile(r"(PS|T|S|Y)\s*(?:x|\*)?\s*(\d+)")


def parse_warps(spec: str) -> tuple[str, ...]:
    """``"Tx2,Sx2"`` -> ``("T", "T", "S", "S")``; raises ConfigError when malformed."""
    text = spec.replace(" ", "")
    kinds: list[str] = []
    pos = 0
    for m in _TOKEN.finditer(text):
        if text[pos : m.start()].strip(","):
            break
        kinds += [m.group(1)] * int(m.group(2))
        pos = m.end()
    if not kinds or text[pos:].strip(","):
        raise ConfigError(
            f"cannot parse warp configuration {spec!r}; write it as in the paper, e.g. 'Tx2,Sx2', 'PSx4', 'Sx1,Tx1' (or 'T2S2')"
        )
    return tuple(kinds)


def canonical_warps(spec: str) -> str:
    """The paper's spelling: ``"T2S2"`` -> ``"Tx2,Sx2"``."""
    kinds = parse_warps(spec)
    groups: list[list] = []
    for k in kinds:
        if groups and groups[-1][0] == k:
            groups[-1][1] += 1
        else:
            groups.append([k, 1])
    return ",".join(f"{k}x{n}" for k, n in groups)


def short_warps(spec: str) -> str:
    """Compact name for file names: ``"Tx2,Sx2"`` -> ``"t2s2"``."""
    return canonical_warps(spec).replace("x", "").replace(",", "").lower()
