"""SWAP (size, weight and power) model: the paper's hardware and quadrotor tables,
the hover power ratio rho, and the board/network recommender."""

from prgflow.swap.recommend import Budget, Candidate, Recommendation, budget_for_quadrotor, recommend
from prgflow.swap.rho import momentum_hover_power, predicted_rho, rho
from prgflow.swap.tables import BOARDS, Board, Quadrotor, board, hardware_table, quadrotor_table

__all__ = [
    "BOARDS",
    "Board",
    "Budget",
    "Candidate",
    "Quadrotor",
    "Recommendation",
    "board",
    "budget_for_quadrotor",
    "hardware_table",
    "momentum_hover_power",
    "predicted_rho",
    "quadrotor_table",
    "recommend",
    "rho",
]
