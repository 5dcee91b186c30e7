"""KNODE-DW residual: numpy and casadi forms agree, files load safely, bad files are refused."""

import json

import casadi as ca
import numpy as np
import pytest

from models import params
from models.downwash import flow_frame_ca, flow_frame_np
from models.knode import (
    KnodeModelError,
    architecture,
    default_model_path,
    from_arrays,
    init_residual,
    load_knode,
    save_knode,
)
from models.rotation import quat_from_rotvec_np, rotation_np

RNG = np.random.default_rng(11)
DW = params.downwash("controller")


def random_residual(arch_name="hardware", seed=0):
    """A residual with random (non-zero) weights in every layer."""
    base = init_residual(architecture(arch_name), seed)
    arrays = {k: RNG.normal(scale=0.8, size=v.shape) for k, v in base.arrays().items()}
    for k in arrays:
        if k.endswith("output_scale"):
            arrays[k] = np.abs(arrays[k]) + 0.05
    return from_arrays(base.arch, arrays, [0.3, 0.05, 0.0], [0.1, 0.04, 0.3])


def random_pairs(n):
    p_top = RNG.normal(scale=0.2, size=(n, 3))
    p_low = p_top + np.c_[RNG.normal(scale=0.08, size=(n, 2)), -RNG.uniform(-0.1, 0.9, n)]
    v_low = RNG.normal(scale=0.4, size=(n, 3))
    q_top = quat_from_rotvec_np(RNG.normal(scale=0.3, size=(n, 3)))
    return p_low, v_low, p_top, q_top


@pytest.mark.parametrize("arch", ["hardware", "simulation"])
def test_numpy_and_casadi_forms_agree(arch):
    model = random_residual(arch)
    mass = 0.034
    f = model.casadi_function(DW, mass)
    pl, vl, pt = (ca.SX.sym(n, 3) for n in ("pl", "vl", "pt"))
    qt = ca.SX.sym("qt", 4)
    torque = ca.Function(
        "tau", [pl, vl, pt, qt], [model.torque_ca(flow_frame_ca(pl, vl, pt, qt, DW))]
    )
    p_low, v_low, p_top, q_top = random_pairs(100)
    ff = flow_frame_np(p_low, v_low, p_top, rotation_np(q_top), DW)
    acc = model.accel_np(ff, mass)
    tau = model.torque_np(ff)
    assert np.count_nonzero(np.linalg.norm(acc, axis=1) > 1e-3) > 30
    assert (np.count_nonzero(np.linalg.norm(tau, axis=1) > 1e-6) > 30) == (arch == "simulation")
    for i in range(len(p_low)):
        args = (p_low[i], v_low[i], p_top[i], q_top[i])
        np.testing.assert_allclose(np.array(f(*args)).ravel(), acc[i], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(np.array(torque(*args)).ravel(), tau[i], rtol=1e-12, atol=1e-16)


def test_residual_structure_gate_and_axis():
    model = random_residual("simulation")
    # above the source (z < 0) the gate is zero: no residual at all
    ff = flow_frame_np(np.array([0.02, 0, 0.3]), np.zeros(3), np.zeros(3), np.eye(3), DW)
    assert np.all(model.accel_np(ff, 0.034) == 0.0) and np.all(model.torque_np(ff) == 0.0)
    # on the jet axis: only an axial force, no radial force and no tilting torque
    ff = flow_frame_np(np.array([0, 0, -0.3]), np.zeros(3), np.zeros(3), np.eye(3), DW)
    acc = model.accel_np(ff, 0.034)
    assert abs(acc[2]) > 1e-3 and np.all(np.abs(acc[:2]) < 1e-6 * abs(acc[2]))
    assert np.linalg.norm(model.torque_np(ff)) < 1e-9
    # acceleration is force / mass
    np.testing.assert_allclose(model.accel_np(ff, 0.068), 0.5 * acc, rtol=1e-14)


def test_team_sum_matches_pairs():
    model = random_residual()
    pos = np.array([[0, 0, 1.4], [0.05, 0, 1.2], [0, 0.02, 0.9]])
    vel = RNG.normal(scale=0.1, size=(3, 3))
    rot = rotation_np(quat_from_rotvec_np(RNG.normal(scale=0.05, size=(3, 3))))
    masses = np.array([0.034, 0.035, 0.033])
    team = model.team_accel_np(pos, vel, rot, DW, masses)
    for i in range(3):
        want = sum(
            model.pair_accel_np(pos[i], vel[i], pos[j], rot[j], DW, masses[i])
            for j in range(3)
            if j != i
        )
        np.testing.assert_allclose(team[i], want, rtol=1e-12, atol=1e-15)
    assert np.all(team[0] == 0.0) and np.linalg.norm(team[2]) > 0


def test_a_new_residual_adds_nothing():
    model = init_residual(architecture("hardware"), seed=3)
    p_low, v_low, p_top, q_top = random_pairs(20)
    ff = flow_frame_np(p_low, v_low, p_top, rotation_np(q_top), DW)
    assert np.all(model.accel_np(ff, 0.034) == 0.0)


def test_save_and_load_round_trip(tmp_path):
    model = random_residual("simulation")
    npz, meta = save_knode(model, tmp_path / "m.npz", seed=5, metrics={"val_loss": 1.0})
    loaded = load_knode(npz)
    assert loaded.arch == model.arch and loaded.metadata["seed"] == 5
    assert json.loads(meta.read_text())["input_normalisation"]["std"] == [0.1, 0.04, 0.3]
    ff = flow_frame_np(*random_pairs(10)[:3], rotation_np(random_pairs(10)[3]), DW)
    np.testing.assert_array_equal(loaded.accel_np(ff, 0.034), model.accel_np(ff, 0.034))
    np.testing.assert_array_equal(loaded.torque_np(ff), model.torque_np(ff))
    assert load_knode(tmp_path / "m.json").arch == model.arch  # either name works


def _saved(tmp_path):
    npz, meta = save_knode(random_residual(), tmp_path / "m")
    return npz, meta, json.loads(meta.read_text())


def test_wrong_version_is_refused(tmp_path):
    npz, meta, data = _saved(tmp_path)
    meta.write_text(json.dumps({**data, "model_version": 2}))
    with pytest.raises(KnodeModelError, match=r"m\.json.*model_version"):
        load_knode(npz)


def test_wrong_shape_is_refused(tmp_path):
    npz, meta, data = _saved(tmp_path)
    data["architecture"]["branches"][0]["hidden"] = [5]
    meta.write_text(json.dumps(data))
    with pytest.raises(KnodeModelError, match=r"m\.npz.*force\.w0.*shape"):
        load_knode(npz)


def test_missing_and_extra_arrays_are_refused(tmp_path):
    npz, _, _ = _saved(tmp_path)
    arrays = dict(np.load(npz))
    np.savez(npz, **{k: v for k, v in arrays.items() if k != "force.b1"})
    with pytest.raises(KnodeModelError, match="force.b1"):
        load_knode(npz)
    np.savez(npz, **arrays, **{"torque.w0": np.zeros((9, 3))})
    with pytest.raises(KnodeModelError, match="unexpected"):
        load_knode(npz)


def test_pickled_objects_are_never_loaded(tmp_path):
    npz, _, _ = _saved(tmp_path)
    arrays = dict(np.load(npz))
    arrays["force.w0"] = np.array([object()] * 12, dtype=object).reshape(4, 3)
    np.savez(npz, **arrays)  # numpy pickles object arrays inside the npz
    with pytest.raises(KnodeModelError, match="npz"):
        load_knode(npz)


def test_nan_weights_and_garbage_files_are_refused(tmp_path):
    npz, meta, _ = _saved(tmp_path)
    arrays = dict(np.load(npz))
    arrays["force.w1"] = np.full((2, 4), np.nan)
    np.savez(npz, **arrays)
    with pytest.raises(KnodeModelError, match="NaN"):
        load_knode(npz)
    npz.write_bytes(b"not a zip file")
    with pytest.raises(KnodeModelError, match="npz"):
        load_knode(npz)
    meta.write_text("{not json")
    with pytest.raises(KnodeModelError, match="JSON"):
        load_knode(npz)
    with pytest.raises(KnodeModelError, match="not found"):
        load_knode(tmp_path / "absent.npz")


def test_shipped_model_loads_and_is_tame():
    """The shipped residual is the hardware model, says how it was made, and stays a small,
    smooth correction over the operating region (no negative damping in v_z^F)."""
    model = load_knode(default_model_path())
    assert model.arch == architecture("hardware")
    meta = model.metadata
    assert meta["training"]["seed"] == meta["seed"] == 0
    assert {d["split"] for d in meta["data"]} == {"train", "validation"}
    assert "tools.train_knode" in meta["command"]
    z, r, v = np.meshgrid(np.linspace(0.15, 0.6, 10), np.linspace(0, 0.5, 6), [-0.5, 0.5])
    p_low = np.stack([r, 0 * r, -z], axis=-1)
    v_low = np.stack([0 * v, 0 * v, -v], axis=-1)  # v_z^F = v for an upright source
    ff = flow_frame_np(p_low, v_low, np.zeros(3), np.eye(3), DW)
    acc = model.accel_np(ff, 0.034)
    assert np.max(np.abs(acc)) < 2.0  # m/s^2; the DW model itself gives up to 4.2 here
    slope = (acc[..., 1, 2] - acc[..., 0, 2]) / 1.0  # d a_z / d v_z^F over [-0.5, 0.5] m/s
    assert np.max(np.abs(slope)) < 2.0
