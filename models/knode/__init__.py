"""The KNODE-DW learned residual (KNODE-DW paper sections III-IV), numpy + casadi.

For a (lower vehicle, source) pair with flow frame F (``models.downwash.flow_frame_*``):

    h0 = ([z, r, v_z^F] - mean) / std                      inputs [m, m, m/s], normalised
    h_{l+1} = tanh(W_l h_l + b_l)                          hidden layers
    y = s * (W_L h_L + b_L)                                output layer, fixed scale s

- force branch, y = (f_r, f_z) [N]: force = gate * (f_r e1 + f_z e3), world frame;
- torque branch (optional), y = (tau_t,) [N m]: torque = gate * tau_t e2 with e2 = e3 x e1, the
  only torque an axially symmetric jet exerts about the lower vehicle's centre; world frame.

The residual acceleration of the pair is force / mass [m/s^2]; the mass divides outside the
network. Both e1 and e2 vanish on the jet axis, so a radial force or a tilting torque cannot
appear for a perfect stack. The total model acceleration of a vehicle is
f_nom + sum over sources m of (DW_m + residual_m) / mass.

Weights live in ``<name>.npz`` (arrays only, loaded with ``allow_pickle=False``) beside
``<name>.json`` (model-definition version, architecture, input normalisation, training
settings and metrics, data, seed). Loading never executes code from either file.
"""

from models.knode.constants import (
    constants_record,
    describe,
    mismatch,
    same_constants,
    trained_downwash,
    trained_on,
)
from models.knode.files import TRAINED_DIR, default_model_path, load_knode, save_knode
from models.knode.residual import (
    BRANCH_OUTPUTS,
    DEFAULT_OUTPUT_SCALE,
    INPUT_NAMES,
    MODEL_FORMAT,
    MODEL_VERSION,
    BranchSpec,
    BranchWeights,
    KnodeArchitecture,
    KnodeModelError,
    KnodeResidual,
    architecture,
    from_arrays,
    init_residual,
)

__all__ = [
    "BRANCH_OUTPUTS",
    "DEFAULT_OUTPUT_SCALE",
    "INPUT_NAMES",
    "MODEL_FORMAT",
    "MODEL_VERSION",
    "TRAINED_DIR",
    "BranchSpec",
    "BranchWeights",
    "KnodeArchitecture",
    "KnodeModelError",
    "KnodeResidual",
    "architecture",
    "constants_record",
    "describe",
    "default_model_path",
    "from_arrays",
    "init_residual",
    "mismatch",
    "load_knode",
    "same_constants",
    "save_knode",
    "trained_downwash",
    "trained_on",
]
