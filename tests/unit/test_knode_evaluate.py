"""The evaluation tool measures what it claims: exact models score zero, missing terms do not."""

import numpy as np
import pytest

pytest.importorskip("torch")

from models.knode import architecture, init_residual  # noqa: E402
from tools.knode.dataset import ActuatorModel  # noqa: E402
from tools.knode.evaluate import evaluate  # noqa: E402
from tools.knode.plots import plot_fit  # noqa: E402
from tools.knode.synthetic import synthesise_flight  # noqa: E402


@pytest.fixture(scope="module")
def controller_world_flight(tmp_path_factory):
    """A flight in a world whose downwash is exactly the controller's DW model."""
    d = tmp_path_factory.mktemp("eval") / "static_top_0.3"
    return synthesise_flight(d, "static_top", 0.3, duration_s=2.0, physics_step_s=0.01,
                             dw_set="controller")  # fmt: skip


def test_exact_model_scores_near_zero_and_nominal_does_not(controller_world_flight):
    zero = init_residual(architecture("hardware"), 0)  # adds nothing: KNODE-DW == DW
    exact = ActuatorModel()  # the synthetic world applies commands without lag
    res = evaluate([controller_world_flight], zero, 10, 0.05, actuator=exact)["all"]
    assert res["dw"]["one_step_vdot_rmse"] < 1e-6
    assert res["nominal"]["one_step_vdot_rmse"] > 0.3
    assert res["knode_dw"]["one_step_vdot_rmse"] == res["dw"]["one_step_vdot_rmse"]
    # over the horizon only the averaging of the 100 Hz commands over 0.05 s steps remains
    assert res["dw"]["horizon_p_end_rmse"] < 0.05 * res["nominal"]["horizon_p_end_rmse"]
    assert np.isfinite(res["dw"]["horizon_vdot_rmse"])


def test_fit_figure_is_written(controller_world_flight, tmp_path):
    out = plot_fit(controller_world_flight, init_residual(architecture("hardware"), 0),
                   tmp_path / "fit.png")  # fmt: skip
    assert out.stat().st_size > 10_000
