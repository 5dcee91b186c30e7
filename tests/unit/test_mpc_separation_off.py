"""With separation constraints off (the default) the controller is today's: the same solver
output, to the last bit here, as the ground station before they existed.

``tests/data/mpc_off_a2d77e0.npz`` holds 60 real-time iterations of a DW MPC climbing 0.4 m
towards a neighbour's downwash (input bounds binding: certified, re-solved and inexact QP
paths), 30 that take hpipm whenever a QP does not certify at once, and 5 full SQP solves
(converge), recorded by this module run as a script on
commit a2d77e0 (interpreted casadi, no compiled code):

    git archive a2d77e0 | tar -x -C /tmp/base
    cd /tmp/base && PYTHONPATH=. python <this file> <out.npz>

The bound (1e-9 on inputs of order 0.3 N and 1 rad/s) is for libm and casadi builds other
than the recording's; on the recording's machine the difference is 0.
"""

import sys
from pathlib import Path

import numpy as np

from groundstation.control.controller import VehicleController
from groundstation.control.settings import ControllerSettings
from models import params
from models.integrators import rk4
from models.nominal import f_nom_np
from models.state import QUAT

GOLDEN = Path(__file__).resolve().parent.parent / "data" / "mpc_off_a2d77e0.npz"
MASS = 0.034
PERIOD_S = 0.005
KEEP_W = 5  # every 5th plan is kept (the file stays small)
NEIGHBOURS = [
    np.r_[0.02, 0.0, 1.2, 0.3, 0, 0, 0, 0, 0, 1.0],  # above the target, moving: its downwash
    np.r_[0.5, 0.3, 0.2, 0, 0, 0, 0, 0, 0, 1.0],
]


RUNS = {  # name: (ticks, settings)
    "rti": (60, dict(mode="rti", qp_resolves=2)),
    "rti_exact": (30, dict(mode="rti", qp_resolves=0, qp_inexact_ticks=0)),  # hpipm
    "converge": (5, dict(mode="converge", qp_resolves=2)),
}


def solves(run: str) -> dict[str, np.ndarray]:
    """Inputs, plans and QP paths of one of ``RUNS``: closed-loop solves on the nominal
    model."""
    ticks, kw = RUNS[run]
    settings = ControllerSettings(variant="dw_mpc", max_neighbours=2, **kw)
    ctrl = VehicleController("golden", settings, MASS, PERIOD_S, compile_code=False)
    g = params.environment().gravity_m_s2
    x = np.r_[0.0, 0.0, 0.6, 0, 0, 0, 0, 0, 0, 1.0]
    state, us, ws, paths = ctrl.initial_state(), [], [], []
    for k in range(ticks):
        t = k * PERIOD_S
        ahead = 0 * (t + settings.step_s * np.arange(settings.horizon_steps + 1))
        ref = np.c_[0.4 + ahead, ahead, 1.0 + ahead, ahead, ahead, ahead]
        state, out = ctrl.step(state, x, NEIGHBOURS, t, ref, deadline_ms=np.inf)
        us.append(out.u)
        ws.append(out.plan.w)
        paths.append(out.qp_path)
        x = rk4(lambda xx, uu: f_nom_np(xx, uu, MASS, g), x, out.u, PERIOD_S)
        x[QUAT] /= np.linalg.norm(x[QUAT])
    return {"u": np.array(us), "w": np.array(ws)[::KEEP_W], "paths": np.array(paths)}


def record(path: str) -> None:
    runs = {run: solves(run) for run in RUNS}
    np.savez_compressed(path, **{f"{m}_{k}": v for m, run in runs.items() for k, v in run.items()})


def test_separation_off_is_the_solver_of_before():
    golden = np.load(GOLDEN)
    for mode in RUNS:
        now = solves(mode)
        assert list(now["paths"]) == list(golden[f"{mode}_paths"])
        assert now["w"].shape == golden[f"{mode}_w"].shape  # no slack variables
        assert np.max(np.abs(now["u"] - golden[f"{mode}_u"])) <= 1e-9
        assert np.max(np.abs(now["w"] - golden[f"{mode}_w"])) <= 1e-9


def test_the_recording_covers_every_qp_path():
    golden = np.load(GOLDEN)
    assert {"kkt", "resolve", "inexact"} <= set(golden["rti_paths"])
    assert "hpipm" in set(golden["rti_exact_paths"])


if __name__ == "__main__":
    record(sys.argv[1])
