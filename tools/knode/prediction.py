"""The flight forms the KNODE evaluation and its plots share: the models' interaction
accelerations and one RK4 step of a vehicle with its sources at constant velocity."""

from __future__ import annotations

import numpy as np

from models import params
from models.downwash import flow_frame_np, pair_force_np
from models.integrators import rk4
from models.knode import KnodeResidual, trained_downwash
from models.nominal import f_nom_np
from models.rotation import rotation_np
from tools.knode.dataset import ActuatorModel, default_actuator

KINDS = ("nominal", "dw", "knode_dw", "truth_dw")


def interaction_accel(kind, residual, x, top_p, top_v, top_q, mask, mass):
    """Modelled interaction acceleration (n, 3) [m/s^2] on the lower vehicle, world frame;
    "dw" and "knode_dw" with the DW constants the residual was trained on."""
    if kind == "nominal":
        return np.zeros(x.shape[:-1] + (3,))
    dw = params.downwash("truth") if kind == "truth_dw" else trained_downwash(residual)
    rot = rotation_np(top_q)
    p, v = x[..., None, 0:3], x[..., None, 3:6]
    force = pair_force_np(p, v, top_p, rot, dw)
    if kind == "knode_dw":
        force = force + residual.force_np(flow_frame_np(p, v, top_p, rot, dw))
    return np.sum(force * mask[..., None], axis=-2) / np.asarray(mass)[..., None]


def step(kind, residual, x, u, top_p, top_v, top_q, mask, mass, dt):
    """One RK4 step of (x (n, 10), sources at constant velocity) -> x, top_p."""
    g = params.environment().gravity_m_s2
    n, k = x.shape[0], top_p.shape[1]

    def f(aug, uu):
        xx, tp = aug[:, :10], aug[:, 10:].reshape(n, k, 3)
        a = interaction_accel(kind, residual, xx, tp, top_v, top_q, mask, mass)
        return np.concatenate([f_nom_np(xx, uu, mass, g, a), top_v.reshape(n, 3 * k)], axis=1)

    aug = rk4(f, np.concatenate([x, top_p.reshape(n, 3 * k)], axis=1), u, np.asarray(dt)[:, None])
    return aug[:, :10], aug[:, 10:].reshape(n, k, 3)


def actuator_for(residual: KnodeResidual | None) -> ActuatorModel:
    """The input model the residual was trained with (default: :func:`default_actuator`)."""
    saved = ((residual.metadata if residual else {}).get("training") or {}).get("actuator")
    return ActuatorModel(**saved) if saved else default_actuator()
