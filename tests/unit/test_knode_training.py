"""Training data from flight logs, and the trainer on synthesised flights."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from models.flightlog import FlightLogWriter, read_flight_log  # noqa: E402
from models.knode import load_knode, save_knode  # noqa: E402
from tools.knode.dataset import ActuatorModel, flight_samples, resample_flight  # noqa: E402
from tools.knode.settings import TrainSettings  # noqa: E402
from tools.knode.synthetic import synthesise_flight  # noqa: E402
from tools.knode.trainer import split_by_flight, train  # noqa: E402


def test_resampling_interpolates_states_and_averages_held_commands(tmp_path):
    with FlightLogWriter(tmp_path, "w") as w:
        for k in range(11):  # states every 0.1 s, moving at 1 m/s in x; yaw flips sign of q
            q = [0, 0, 0, 1.0] if k % 2 == 0 else [0, 0, 0, -1.0]
            w.append_state(0.1 * k, "a", [0.1 * k, 0, 1], [1, 0, 0], q)
            w.append_state(0.1 * k, "b", [0.1 * k, 0, 1.3], [1, 0, 0], [0, 0, 0, 1])
        for k in range(21):  # commands every 0.05 s: thrust 0.3 then 0.4 alternately
            w.append_command(0.05 * k, "a", 0.3 if k % 2 == 0 else 0.4, [0, 0, 0.1 * k])
    tracks = resample_flight(read_flight_log(tmp_path), dt=0.1, actuator=ActuatorModel())
    a = tracks["a"]
    np.testing.assert_allclose(a.x[:, 0], 0.1 * np.arange(11), atol=1e-12)
    np.testing.assert_allclose(np.abs(a.x[:, 9]), 1.0, atol=1e-12)  # sign-aligned, unit
    np.testing.assert_allclose(a.u[:-1, 0], 0.35, atol=1e-12)  # mean of 0.3 and 0.4 held
    np.testing.assert_allclose(a.u[:-1, 3], 0.1 * (2 * np.arange(10) + 0.5), atol=1e-12)
    assert a.valid[:-1].all() and not a.has_rates
    assert tracks["b"].state_valid.all() and not tracks["b"].valid.any()  # no commands


def test_gaps_make_samples_invalid(tmp_path):
    with FlightLogWriter(tmp_path, "w") as w:
        for t in [0.0, 0.01, 0.02, 0.03, 0.2, 0.21, 0.22]:
            w.append_state(t, "a", [0, 0, 1], [0, 0, 0], [0, 0, 0, 1])
            w.append_command(t, "a", 0.33, [0, 0, 0])
    tr = resample_flight(read_flight_log(tmp_path), dt=0.01)["a"]
    assert tr.valid[:3].all() and not tr.valid[5:18].any() and tr.valid[20]


def test_samples_only_where_the_pair_gate_is_open(tmp_path):
    d = synthesise_flight(tmp_path / "f", "static_top", 0.3, duration_s=1.0, physics_step_s=0.01)
    s = flight_samples(read_flight_log(d), dt=0.01, actuator=ActuatorModel())
    assert len(s) > 50
    assert np.all(s.x0[:, 2] < s.top_p[:, 0, 2])  # only the lower vehicle learns
    np.testing.assert_allclose(s.x1[:-1, :3], s.x0[1:, :3])


def test_split_is_by_flight_and_seeded(tmp_path):
    dirs = [tmp_path / f"f{i}" for i in range(8)]
    tr, va = split_by_flight(dirs, 0.25, seed=1)
    assert len(va) == 2 and not set(tr) & set(va) and set(tr) | set(va) == set(dirs)
    assert split_by_flight(dirs, 0.25, seed=1) == (tr, va)


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    root = tmp_path_factory.mktemp("flights")
    specs = [("static_top", 0.3), ("stacked", 0.4), ("static_top", 0.4)]
    return [
        synthesise_flight(
            root / f"{sc}_{sep}", sc, sep, duration_s=3.0, physics_step_s=0.01, seed=i
        )  # fmt: skip
        for i, (sc, sep) in enumerate(specs)
    ]


@pytest.mark.slow
def test_training_beats_dw_and_is_reproducible(flights, tmp_path):
    # the synthetic world applies commands exactly: no motor lag in the input model
    settings = TrainSettings(epochs=15, learning_rate=2e-2, batch_size=1024, seed=3,
                             motor_time_constant_s=0.0)  # fmt: skip
    model, meta = train(flights[:2], flights[2:], settings, progress=False)
    one = meta["metrics"]["one_step"]["validation"]
    assert one["knode_dw"]["vdot_rmse_m_s2"] < 0.7 * one["dw"]["vdot_rmse_m_s2"]
    assert one["dw"]["vdot_rmse_m_s2"] < one["nominal"]["vdot_rmse_m_s2"]
    again, _ = train(flights[:2], flights[2:], settings, progress=False)
    for k, v in model.arrays().items():
        np.testing.assert_array_equal(again.arrays()[k], v)
    npz, js = save_knode(model, tmp_path / "m")
    loaded = load_knode(npz)
    assert loaded.metadata["training"]["seed"] == 3
    saved = json.loads(js.read_text())
    assert {d["split"] for d in saved["data"]} == {"train", "validation"}
    assert saved["metrics"]["samples"]["validation"] > 0


def test_torque_branch_needs_13_state_data(tmp_path):
    for i in range(2):
        with FlightLogWriter(tmp_path / f"f{i}", "w") as w:
            for k in range(30):
                w.append_state(
                    0.01 * k, "top", [0, 0, 1.3], [0, 0, 0], [0, 0, 0, 1], source="mocap"
                )
                w.append_state(
                    0.01 * k, "low", [0, 0, 1.0], [0, 0, 0], [0, 0, 0, 1], source="mocap"
                )
                w.append_command(0.01 * k, "low", 0.33, [0, 0, 0])
    settings = TrainSettings(arch="simulation", epochs=1)
    with pytest.raises(ValueError, match="13-state"):
        train([tmp_path / "f0"], [tmp_path / "f1"], settings, progress=False)


def test_the_actuator_model_delays_and_lags_the_thrust():
    tu = np.array([0.0, 1.0, 2.0])
    u = np.array([[0.2, 0, 0, 0], [0.4, 1, 0, 0], [0.4, 1, 0, 0]])
    t, applied = ActuatorModel(latency_s=0.01, motor_time_constant_s=0.05).applied(tu, u)
    after = t >= 1.01
    lag = t[after] - 1.01
    want = 0.4 - 0.2 * np.exp(-lag / 0.05)
    np.testing.assert_allclose(applied[after, 0][5:500], want[5:500], atol=2e-3)
    assert np.all(applied[(t > 1.0) & (t < 1.01), 1] == 0)  # rates only delayed
    assert np.all(applied[t > 1.011, 1] == 1)


def test_training_on_an_identified_table_records_and_uses_its_constants(flights, tmp_path):
    from models.downwash_table import DownwashTable, FitProvenance, table_text
    from models.knode import trained_downwash
    from models.params import DragSet

    table = tmp_path / "dw.toml"
    table.write_text(table_text(DownwashTable(DragSet(0.5, 0.07), None, FitProvenance())))
    plain = TrainSettings(epochs=1, seed=3, motor_time_constant_s=0.0)
    on_table = TrainSettings(epochs=1, seed=3, motor_time_constant_s=0.0, downwash_file=str(table))
    _, meta = train(flights[:2], flights[2:], plain, progress=False)
    model, meta_t = train(flights[:2], flights[2:], on_table, progress=False)
    record = meta_t["training"]["dw_constants"]
    assert (record["drag_coefficient"], record["spread"], record["table"]) == (
        0.5,
        0.07,
        str(table),
    )
    assert meta["training"]["dw_constants"]["table"] == ""
    npz, _ = save_knode(model, tmp_path / "m")
    assert trained_downwash(load_knode(npz)).drag == DragSet(0.5, 0.07)
    dw, dw_t = (m["metrics"]["one_step"]["validation"]["dw"]["loss"] for m in (meta, meta_t))
    assert dw_t != pytest.approx(dw, rel=1e-3)  # the physics term flew the table's C_D


@pytest.mark.parametrize("gain", [1.0, 1.05])
def test_the_thrust_bias_is_measured_out_of_the_jet_and_removed(tmp_path, gain):
    """A lower vehicle whose rotors give 5 % more thrust than it commands: the bias measured
    where no jet reaches it is that 5 % of its weight in acceleration, and it is added to the
    thrust of the samples in the jet, which a residual would otherwise learn as downwash."""
    from tools.knode.dataset import load_samples

    flight = synthesise_flight(tmp_path / "f", "static_top", 0.3, duration_s=4.0,
                               physics_step_s=0.01, low_thrust_gain=gain)  # fmt: skip
    raw, _ = load_samples([flight], 0.01, actuator=ActuatorModel(0.0, 0.0))
    fixed, _ = load_samples([flight], 0.01, actuator=ActuatorModel(0.0, 0.0),
                            remove_thrust_bias=True)  # fmt: skip
    bias = fixed.thrust_bias_n / fixed.mass
    assert np.all(raw.thrust_bias_n == 0.0) and np.ptp(bias) == 0.0
    assert bias[0] == pytest.approx(9.81 * (gain - 1.0), abs=0.05)
    np.testing.assert_allclose(fixed.u[:, 0] - raw.u[:, 0], fixed.thrust_bias_n)
