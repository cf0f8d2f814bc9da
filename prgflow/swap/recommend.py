"""Pick the network and board for a quadrotor: the paper's rule (Sec. "Hardware Aware Design").

Rule (paper, Fig. "CompileDiffBoard"): among the (board, network, runtime)
combinations that fit the SWAP budget, keep those whose average error is at
most 2.5 px, then take the one with the highest FPS.

"Average error" is read here as the mean of the median scale and translation
errors, ``(E_scale + E_trans) / 2`` in paper px, on the evaluation set the
caller chose (default: gamma1-clean); the paper does not spell it out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from prgflow.errors import InputError
from prgflow.swap.tables import Board, quadrotor_table

MAX_AVG_ERROR_PX = 2.5  # paper, Fig. "CompileDiffBoard" caption


@dataclass(frozen=True)
class Budget:
    """Limits on the computer; ``None`` = no limit."""

    weight_g: float | None = None
    volume_cm3: float | None = None
    power_w: float | None = None
    reason: str = "given"

    def violations(self, b: Board) -> list[str]:
        out = []
        for label, limit, value, unit in (
            ("weight", self.weight_g, b.weight_g, "g"),
            ("volume", self.volume_cm3, b.volume_cm3, "cm^3"),
            ("power", self.power_w, b.max_power_w, "W"),
        ):
            if limit is not None and value > limit:
                out.append(f"{label} {value:g} {unit} > {limit:g} {unit}")
        return out


@dataclass(frozen=True)
class FpsEntry:
    board: str
    model: str
    runtime: str
    fps: float
    source: str = "user"  # "measured" (this repo's benchmark) or "user" (entered)


@dataclass(frozen=True)
class Candidate:
    board: Board
    entry: FpsEntry
    avg_error_px: float | None
    rejected: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.rejected


@dataclass
class Recommendation:
    budget: Budget
    best: Candidate | None
    candidates: list[Candidate] = field(default_factory=list)
    max_error_px: float = MAX_AVG_ERROR_PX

    def explain(self) -> list[str]:
        """Human-readable lines saying why the winner won and why the others lost."""
        b = self.budget
        lines = [f"budget ({b.reason}): weight <= {b.weight_g} g, volume <= {b.volume_cm3} cm^3, power <= {b.power_w} W"]
        lines.append(f"rule: average error <= {self.max_error_px:g} px, then maximum FPS")
        for c in sorted(self.candidates, key=lambda c: (not c.ok, -c.entry.fps)):
            err = "unknown" if c.avg_error_px is None else f"{c.avg_error_px:.2f} px"
            tag = "ok" if c.ok else "rejected: " + "; ".join(c.rejected)
            lines.append(f"  {c.board.name} | {c.entry.model} [{c.entry.runtime}] | {c.entry.fps:.1f} FPS ({c.entry.source}) | error {err} | {tag}")
        if self.best is None:
            lines.append("no combination satisfies the budget and the error limit")
        else:
            w = self.best
            lines.append(f"best: {w.entry.model} [{w.entry.runtime}] on {w.board.name} at {w.entry.fps:.1f} FPS "
                         f"(error {w.avg_error_px:.2f} px <= {self.max_error_px:g}; fastest that fits)")
        return lines


def budget_for_quadrotor(size_mm: float) -> Budget:
    """The computer weight the paper gives the largest frame of Table "QuadConfig" not above ``size_mm``."""
    rows = [q for q in quadrotor_table() if q.size_mm <= size_mm]
    if not rows:
        smallest = quadrotor_table()[0].size_mm
        raise InputError(f"no quadrotor configuration at or below {size_mm:g} mm; the paper's smallest is {smallest:g} mm")
    q = rows[-1]
    return Budget(weight_g=q.computer_weight_g, reason=f"{q.size_mm:g} mm frame of Table QuadConfig carries {q.computing_board}, {q.computer_weight_g:g} g")


def error_lookup(errors: dict[str, float], model: str, runtime: str) -> float | None:
    """Error of ``model`` under ``runtime`` (key ``"model@runtime"``), else of ``model`` itself."""
    return errors.get(f"{model}@{runtime}", errors.get(model))


def recommend(budget: Budget, entries: list[FpsEntry], boards: dict[str, Board], errors: dict[str, float],
              max_error_px: float = MAX_AVG_ERROR_PX) -> Recommendation:
    """Apply the paper's rule to every (board, network, runtime) with a known FPS."""
    if not entries:
        raise InputError("no FPS figures: pass measured benchmark results (--measured) or entered ones (--fps)")
    cands = []
    for e in entries:
        if e.board not in boards:
            raise InputError(f"FPS given for board {e.board!r} whose size, weight and power are unknown; define it with --board-spec")
        if not e.fps > 0:
            raise InputError(f"FPS of {e.model} on {e.board} must be positive, got {e.fps}")
        b = boards[e.board]
        err = error_lookup(errors, e.model, e.runtime)
        why = budget.violations(b)
        if err is None:
            why.append("no error figure for this network")
        elif err > max_error_px:
            why.append(f"error {err:.2f} px > {max_error_px:g} px")
        cands.append(Candidate(b, e, err, tuple(why)))
    ok = [c for c in cands if c.ok]
    best = max(ok, key=lambda c: c.entry.fps) if ok else None
    return Recommendation(budget, best, cands, max_error_px)
