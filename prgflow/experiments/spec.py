"""Experiment tables as data: what to train, what to test, the paper's numbers, the layout.

A :class:`TableSpec` is a list of :class:`Row` s and :class:`Column` s.  A row
names the run it needs (:class:`RunSpec`: architecture, size, warps, input,
loss, gamma, DA, compression method) and how to test it; a column names a
metric on a frozen set.  The paper's value of a cell sits in ``Row.paper``
under the column's key and is only ever printed in a column headed "paper".

Cell semantics: column ``(metric, gamma, da=False)`` of a row is ``metric`` of
``row.run`` on ``{gamma}-da`` if ``row.test_da`` else ``{gamma}-clean``;
column ``(metric, gamma, da=True)`` (Table DiffCompression's right half) is
``metric`` of ``row.run_da`` on ``{gamma}-da``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field

from prgflow.errors import ConfigError
from prgflow.paper import IDENTITY

METHODS = ("scratch", "distill", "projection")


@dataclass(frozen=True)
class RunSpec:
    """One network to train (the training budget is added by the runner)."""

    arch: str = "vanilla"
    size: str = "large"
    warps: str = "PSx1"
    grey: bool = False  # the paper trains on RGB unless a row says G
    input: str = "I"  # network input representation: I | G | Z(I) | Z(G)
    loss: str = "supervised"  # or a photometric shorthand, e.g. "SSIM(I) + 0.1*L1(C(I))"
    gamma: str = "gamma1"
    da: bool = False
    method: str = "scratch"  # scratch | distill (L_TS) | projection (L_Proj, trained with its teacher)
    teacher: "RunSpec | None" = None
    self_supervised: tuple = ()  # (name, value) options of SelfSupervisedLoss, e.g. (("symmetric", True),)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"unknown compression method {self.method!r}; use one of {METHODS}")
        if self.method != "scratch" and self.teacher is None:
            raise ConfigError(f"method {self.method!r} needs a teacher RunSpec")

    def as_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["teacher"] = None if self.teacher is None else self.teacher.as_dict()
        if not self.self_supervised:  # absent when unused, so older run hashes stay valid
            d.pop("self_supervised")
        else:
            d["self_supervised"] = [list(kv) for kv in self.self_supervised]
        return d

    def key(self, budget: dict) -> str:
        """Hash of the spec and the training budget: the run's folder name."""
        blob = json.dumps({"spec": self.as_dict(), "budget": budget}, sort_keys=True)
        return hashlib.sha1(blob.encode()).hexdigest()[:12]

    def describe(self) -> str:
        extra = "" if self.method == "scratch" else f" {self.method} from {self.teacher.arch}-{self.teacher.size}"
        return f"{self.arch} {self.size} {self.warps} in={self.input}{' grey' if self.grey else ''} loss={self.loss} {self.gamma}{' DA' if self.da else ''}{extra}"


@dataclass(frozen=True)
class Column:
    metric: str  # e_scale | e_trans | flops_g | params_m | ms_per_pair
    gamma: str = ""  # gamma1 | gamma2 ("" for model-level metrics)
    da: bool = False

    @property
    def key(self) -> str:
        if not self.gamma:
            return self.metric
        return f"{self.metric}/{self.gamma}{'/da' if self.da else ''}"

    @property
    def set_label(self) -> str:
        """The frozen-set part of the key, e.g. "gamma1" or "gamma1/da" (a row's test_da shows in its label)."""
        return f"{self.gamma}{'/da' if self.da else ''}"

    @property
    def header(self) -> str:
        names = {"e_scale": "E_scale", "e_trans": "E_trans", "flops_g": "FLOPs (G)", "params_m": "Params (M)", "ms_per_pair": "Time (ms)"}
        g = {"gamma1": " g1", "gamma2": " g2", "": ""}[self.gamma]
        return f"{names[self.metric]}{' (DA)' if self.da else ''}{g}"


@dataclass(frozen=True)
class Row:
    label: str
    run: RunSpec | None  # None: the identity predictor (all zeros)
    paper: dict = field(default_factory=dict)
    test_input: str = ""  # "" = as trained; else I | G | Z(I) | Z(G) at test time
    test_da: bool = False
    run_da: RunSpec | None = None  # the DA-trained twin, for da=True columns


@dataclass(frozen=True)
class TableSpec:
    name: str
    title: str
    caption: str
    columns: tuple[Column, ...]
    rows: tuple[Row, ...]
    notes: str = ""

    def runs(self) -> list[RunSpec]:
        """Every run the table needs, teachers first, each once."""
        out: list[RunSpec] = []

        def add(spec: RunSpec | None) -> None:
            if spec is None:
                return
            add(spec.teacher)
            if spec not in out:
                out.append(spec)

        for r in self.rows:
            add(r.run)
            add(r.run_da)
        return out


ERROR_COLUMNS = (
    Column("e_scale", "gamma1"),
    Column("e_scale", "gamma2"),
    Column("e_trans", "gamma1"),
    Column("e_trans", "gamma2"),
)
MODEL_COLUMNS = (Column("flops_g"), Column("params_m"))


def paper_errors(es1, es2, et1, et2, flops=None, params=None) -> dict:
    """The paper's numbers of one row in the standard layout (E_scale g1, g2, E_trans g1, g2, FLOPs, params)."""
    out = {"e_scale/gamma1": es1, "e_scale/gamma2": es2, "e_trans/gamma1": et1, "e_trans/gamma2": et2}
    if flops is not None:
        out.update(flops_g=flops, params_m=params)
    return out


IDENTITY_PAPER = paper_errors(*IDENTITY)  # the identity row every error table of the paper starts with (prgflow.paper)
