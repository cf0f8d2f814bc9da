"""The paper's loss shorthand (its Eq. "LossShorthand") parsed into one loss object.

Grammar (recursive descent, one function per rule)::

    loss      := term (("+" | "-") term)*
    term      := [NUMBER ["*"]] distance
    distance  := DIST "(" transform ("," transform)* ")"
    transform := LEAF | OP "(" transform ")"

``DIST`` is a name of :data:`prgflow.losses.photometric.DISTANCES` (``L1``,
``Chab``, ``SSIM``, ``Robust``); ``LEAF`` / ``OP`` are names of
:data:`prgflow.losses.transforms.TRANSFORMS` (``I``, ``G`` / ``Z``, ``C``).
The weight of a term is its Lagrange multiplier (the paper's ``lambda_i``); the
first term usually has weight 1 (the metric ``D``), the others are regularisers
``R_i``.  A distance with several transforms, e.g. ``Robust(I, C(I))`` (paper,
Table DiffLossFunc), is the sum of the distance on each transform, each with its
own learnable parameters.

Examples: ``"SSIM(I) + 5.0 D_L1(Z(I))"`` is written ``"SSIM(I) + 5.0*L1(Z(I))"``;
``"Robust(I, C(I))"``; ``"0.5 Chab(G) - 0.1*L1(Z(G))"`` (a negative weight is
allowed but rarely sensible).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import torch
from torch import nn

from prgflow.errors import ConfigError
from prgflow.losses.photometric import DISTANCES, erode_mask
from prgflow.losses.transforms import TRANSFORMS, TransformExpr


class LossSpecError(ConfigError):
    """A loss shorthand string that does not parse."""


_TOKEN = re.compile(r"\s*(?:(?P<num>\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?)|(?P<name>[A-Za-z_][A-Za-z0-9_]*)|(?P<op>[()+\-*,]))")


@dataclass(frozen=True)
class Token:
    kind: str  # "num" | "name" | "op" | "end"
    text: str
    pos: int


def tokenize(text: str) -> list[Token]:
    tokens, pos = [], 0
    while pos < len(text):
        if text[pos:].strip() == "":
            break
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            raise _error(text, pos, f"unexpected character {text[pos:].lstrip()[:1]!r}")
        kind = m.lastgroup or "op"
        tokens.append(Token(kind, m.group(kind), m.start(kind)))
        pos = m.end()
    tokens.append(Token("end", "", len(text)))
    return tokens


def _error(text: str, pos: int, what: str) -> LossSpecError:
    return LossSpecError(
        f"bad loss shorthand {text!r}: {what} at character {pos + 1}; write e.g. \"SSIM(I) + 0.1*L1(C(I))\" "
        f"(distances: {', '.join(DISTANCES.names())}; transforms: {', '.join(TRANSFORMS.names())})"
    )


@dataclass(frozen=True)
class TermSpec:
    weight: float
    distance: str
    transforms: tuple[TransformExpr, ...]

    def __str__(self) -> str:
        args = ", ".join(str(t) for t in self.transforms)
        return f"{self.distance}({args})" if self.weight == 1.0 else f"{self.weight:g}*{self.distance}({args})"


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = tokenize(text)
        self.i = 0

    @property
    def tok(self) -> Token:
        return self.tokens[self.i]

    def fail(self, what: str) -> LossSpecError:
        shown = self.tok.text or "end of text"
        return _error(self.text, self.tok.pos, f"{what}, found {shown!r}")

    def take(self, kind: str, text: str | None = None) -> Token:
        t = self.tok
        if t.kind != kind or (text is not None and t.text != text):
            raise self.fail(f"expected {text or kind!r}")
        self.i += 1
        return t

    def at(self, kind: str, text: str | None = None) -> bool:
        return self.tok.kind == kind and (text is None or self.tok.text == text)

    # loss := term (("+" | "-") term)*
    def loss(self) -> list[TermSpec]:
        sign = -1.0 if self.at("op", "-") else 1.0
        if self.at("op", "-") or self.at("op", "+"):
            self.i += 1
        terms = [self.term(sign)]
        while self.at("op", "+") or self.at("op", "-"):
            sign = 1.0 if self.take("op").text == "+" else -1.0
            terms.append(self.term(sign))
        if not self.at("end"):
            raise self.fail("expected '+', '-' or the end")
        return terms

    # term := [NUMBER ["*"]] distance
    def term(self, sign: float) -> TermSpec:
        weight = 1.0
        if self.at("num"):
            weight = float(self.take("num").text)
            if self.at("op", "*"):
                self.i += 1
        name, transforms = self.distance()
        return TermSpec(sign * weight, name, transforms)

    # distance := DIST "(" transform ("," transform)* ")"
    def distance(self) -> tuple[str, tuple[TransformExpr, ...]]:
        if not self.at("name"):
            raise self.fail("expected a distance name")
        name = self.tok.text.removeprefix("D_")  # accept the paper's D_SSIM spelling too
        if name not in DISTANCES:
            raise self.fail(f"unknown distance (known: {', '.join(DISTANCES.names())})")
        self.i += 1
        self.take("op", "(")
        args = [self.transform()]
        while self.at("op", ","):
            self.i += 1
            args.append(self.transform())
        self.take("op", ")")
        return name, tuple(args)

    # transform := LEAF | OP "(" transform ")"
    def transform(self) -> TransformExpr:
        if not self.at("name") or self.tok.text not in TRANSFORMS:
            raise self.fail(f"expected a transform ({', '.join(TRANSFORMS.names())})")
        kind = TRANSFORMS.get(self.take("name").text)
        if kind.arity == 0:
            return TransformExpr(kind.name)
        if not self.at("op", "("):
            raise self.fail(f"transform {kind.name} needs an argument, e.g. {kind.name}(I)")
        self.i += 1
        arg = self.transform()
        self.take("op", ")")
        return TransformExpr(kind.name, arg)


def parse_terms(text: str) -> list[TermSpec]:
    if not isinstance(text, str) or not text.strip():
        raise LossSpecError("empty loss shorthand; write e.g. \"SSIM(I) + 0.1*L1(C(I))\"")
    return _Parser(text).loss()


def parse_transform_expr(text: str) -> TransformExpr:
    p = _Parser(text)
    out = p.transform()
    if not p.at("end"):
        raise p.fail("expected the end of the transform")
    return out


class PhotometricLoss(nn.Module):
    """``sum_i lambda_i D_i(T_i(A), T_i(B))`` over the parsed terms (masked).

    ``forward(a, b, mask)`` with ``[B, C, H, W]`` images and an optional
    ``[B, 1, H, W]`` validity mask; the mask is eroded by each transform's
    support radius so that no pixel whose transform saw an invalid pixel counts.
    """

    def __init__(self, terms: list[TermSpec]) -> None:
        super().__init__()
        self.terms = list(terms)
        self.distances = nn.ModuleList(
            nn.ModuleList(DISTANCES.get(t.distance)() for _ in t.transforms) for t in self.terms
        )

    def forward(self, a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        total = a.new_zeros(())
        for term, dists in zip(self.terms, self.distances):
            for transform, dist in zip(term.transforms, dists):
                m = None if mask is None else erode_mask(mask, transform.support)
                total = total + term.weight * dist(transform(a), transform(b), m)
        return total

    def __str__(self) -> str:
        out = str(self.terms[0])
        for t in self.terms[1:]:
            out += f" - {TermSpec(-t.weight, t.distance, t.transforms)}" if t.weight < 0 else f" + {t}"
        return out


def parse_loss(text: str) -> PhotometricLoss:
    """``parse_loss("SSIM(I) + 0.1*L1(C(I))")`` -> a :class:`PhotometricLoss` module."""
    return PhotometricLoss(parse_terms(text))
