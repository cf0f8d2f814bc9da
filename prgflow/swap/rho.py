"""Hover power ratio rho (paper Sec. "Hardware Aware Design") and a first-principles estimate.

``rho = P_hover(with computer) / P_hover(without computer)``: 1.0 is the ideal,
larger means the autonomy (computer weight *and* its power draw) costs more.

The estimate uses ideal momentum theory for a hovering rotor (Leishman,
*Principles of Helicopter Aerodynamics*, eq. 2.14): ``P = T^{3/2} / sqrt(2 rho_air A)``,
so at a fixed rotor disk area the induced power scales as mass^{3/2}.
"""

from __future__ import annotations

import numpy as np

from prgflow.errors import InputError


def rho(auto_hover_power_w: float | np.ndarray, hover_power_w: float | np.ndarray) -> np.ndarray:
    """Paper's definition: hover power with the computer over hover power without it."""
    auto = np.asarray(auto_hover_power_w, dtype=np.float64)
    manual = np.asarray(hover_power_w, dtype=np.float64)
    if np.any(manual <= 0) or np.any(auto <= 0):
        raise InputError("hover powers must be positive watts")
    return auto / manual


def momentum_hover_power(mass_g: float | np.ndarray, rotor_diameter_mm: float, n_rotors: int = 4,
                         figure_of_merit: float = 1.0, air_density: float = 1.225) -> np.ndarray:
    """Ideal hover power (W) of ``n_rotors`` rotors lifting ``mass_g`` (momentum theory, eq. 2.14 / FM)."""
    if rotor_diameter_mm <= 0 or n_rotors < 1 or not 0 < figure_of_merit <= 1:
        raise InputError("need a positive rotor diameter, at least one rotor and 0 < figure of merit <= 1")
    thrust_per_rotor = np.asarray(mass_g, dtype=np.float64) * 1e-3 * 9.81 / n_rotors
    area = np.pi * (rotor_diameter_mm * 1e-3 / 2) ** 2
    return n_rotors * thrust_per_rotor**1.5 / np.sqrt(2 * air_density * area) / figure_of_merit


def predicted_rho(total_weight_g: float, computer_weight_g: float, computer_power_w: float, hover_power_w: float) -> float:
    """Estimate rho from the airframe's manual hover power and the computer's weight and power.

    ``P_auto = P_manual * (M / (M - m_c))^{3/2} + P_c`` (mass^{3/2} law above), so
    ``rho = (M / (M - m_c))^{3/2} + P_c / P_manual``.
    """
    if not 0 <= computer_weight_g < total_weight_g:
        raise InputError(f"computer weight {computer_weight_g} g must be below the total weight {total_weight_g} g")
    if hover_power_w <= 0 or computer_power_w < 0:
        raise InputError("hover power must be positive and computer power non-negative")
    return float((total_weight_g / (total_weight_g - computer_weight_g)) ** 1.5 + computer_power_w / hover_power_w)
