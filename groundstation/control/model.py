"""The controller's prediction model for each variant (paper eq. 7), in casadi.

    x_dot = f_nom(x, u) + [0, a_dw + a_res + a_sigma, 0]

with a_dw the DW force of every neighbour (controller constant set) divided by the mass,
a_res the learned KNODE-DW residual of every neighbour (KNODE-DW variants only) and a_sigma
the L1 disturbance estimate (L1 variants; see groundstation/control/l1.py for its sign).
Neighbour states enter as parameters, so one compiled model serves every formation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import casadi as ca

from models.downwash import FlowFrameCa, flow_frame_ca, pair_force_ca
from models.nominal import f_nom_ca
from models.params import DownwashParams
from models.state import POS, VEL


class PairResidual(Protocol):
    """A learned correction of the pairwise downwash, expressible in casadi.

    ``accel_ca`` maps the flow frame of one (vehicle, neighbour) pair to an acceleration of
    the vehicle [m/s^2, world frame]; it must already include the pair gate.
    """

    def accel_ca(self, ff: FlowFrameCa, mass_kg: float) -> ca.SX: ...


@dataclass(frozen=True)
class NeighbourSymbols:
    """Casadi symbols of one neighbour slot: position [m, world], quaternion xyzw, presence."""

    position: ca.SX
    quaternion: ca.SX
    present: ca.SX


@dataclass(frozen=True)
class PredictionModel:
    """The continuous-time model of one variant, with its physical constants."""

    mass_kg: float
    gravity_m_s2: float
    downwash: Literal["none", "dw", "knode_dw"]
    dw_params: DownwashParams
    residual: PairResidual | None = None

    def interaction_accel(self, x: ca.SX, neighbours: list[NeighbourSymbols]) -> ca.SX:
        """Sum over neighbours of the modelled interaction acceleration [m/s^2, world]."""
        total = ca.SX.zeros(3)
        if self.downwash == "none":
            return total
        p, v = x[POS], x[VEL]
        for nb in neighbours:
            pair = pair_force_ca(p, v, nb.position, nb.quaternion, self.dw_params) / self.mass_kg
            if self.downwash == "knode_dw" and self.residual is not None:
                ff = flow_frame_ca(p, v, nb.position, nb.quaternion, self.dw_params)
                pair = pair + self.residual.accel_ca(ff, self.mass_kg)
            total = total + nb.present * pair
        return total

    def xdot(self, x, u, neighbours: list[NeighbourSymbols], a_sigma) -> ca.SX:
        """x_dot of paper eq. 7 for casadi x (10), u (4), L1 estimate a_sigma (3)."""
        return self.xdot_with(x, u, self.interaction_accel(x, neighbours) + a_sigma)

    def xdot_with(self, x, u, a_ext) -> ca.SX:
        """x_dot with a given external acceleration a_ext [m/s^2, world]."""
        return f_nom_ca(x, u, self.mass_kg, self.gravity_m_s2, a_ext)
