"""Interaction models of the plant: truth downwash, below-interaction, ground effect, plug-ins."""

import numpy as np
import pytest

from drivers.radio.setpoint import ThrustCalibration, encode_setpoint
from models import params
from models.downwash import team_wrench_np
from models.plant.interactions import (
    BelowInteraction,
    GroundEffect,
    InteractionModel,
    TruthDownwash,
)
from models.plant.layout import GUST_CHANNELS, A
from models.plant.plant import Plant
from models.plant.settings import (
    BelowInteractionSettings,
    GroundEffectSettings,
    PlantSettings,
    TurbulenceSettings,
)
from models.plant.vehicle import VehicleSpec
from models.rotation import quat_from_rotvec_np, rotation_np

VP = params.crazyflie()
ENV = params.environment()
CAL = ThrustCalibration("2026.04", 0.18)
WEIGHT = VP.mass_kg * ENV.gravity_m_s2
RNG = np.random.default_rng(11)
LEVEL = np.broadcast_to(np.eye(3), (2, 3, 3))


def make_plant(positions, interactions=None, **settings):
    specs = [VehicleSpec(f"cf{i + 1}", VP, CAL, tuple(p)) for i, p in enumerate(positions)]
    return Plant(PlantSettings(backend="vm", **settings), specs, interactions)


def hover_flight(plant, duration, state=None):
    state = state or plant.initial_state(airborne=True)
    sp = encode_setpoint(WEIGHT, (0.0, 0.0, 0.0), CAL)
    events = []
    while state.t_s < duration - 1e-9:
        state, ev = plant.step(state, {n: sp for n in plant.names}, state.t_s + 0.0025)
        events += ev
    return state, events


def test_truth_downwash_at_hover_thrust_is_the_models_downwash():
    dw = TruthDownwash([VP] * 3, params.downwash("truth"), ENV)
    for _ in range(20):
        pos = np.c_[RNG.normal(scale=0.05, size=(3, 2)), [1.0, 0.75, 0.5] + RNG.normal(0, 0.05, 3)]
        vel = RNG.normal(scale=0.3, size=(3, 3))
        rot = rotation_np(quat_from_rotvec_np(RNG.normal(scale=0.1, size=(3, 3))))
        f, t = dw.wrench(pos, vel, rot, np.full(3, WEIGHT), 0.0)
        f_ref, t_ref = team_wrench_np(pos, vel, rot, params.downwash("truth"))
        np.testing.assert_allclose(f, f_ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(t, t_ref, rtol=1e-9, atol=1e-14)


def test_a_source_with_motors_off_blows_nothing():
    dw = TruthDownwash([VP] * 2, params.downwash("truth"), ENV)
    pos = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.7]])
    on, _ = dw.wrench(pos, np.zeros((2, 3)), LEVEL, np.array([WEIGHT, WEIGHT]), 0.0)
    off, _ = dw.wrench(pos, np.zeros((2, 3)), LEVEL, np.array([0.0, WEIGHT]), 0.0)
    half, _ = dw.wrench(pos, np.zeros((2, 3)), LEVEL, np.array([0.5 * WEIGHT, WEIGHT]), 0.0)
    strong, _ = dw.wrench(pos, np.zeros((2, 3)), LEVEL, np.array([2 * WEIGHT, WEIGHT]), 0.0)
    assert on[1, 2] < 0.0 and off[1, 2] == 0.0
    assert half[1, 2] == pytest.approx(0.5 * on[1, 2], rel=0.02)  # V^2 ~ T below hover
    # above hover the jet is capped: a stack's momentum is not counted twice
    assert strong[1, 2] == pytest.approx(on[1, 2], rel=1e-9)


def test_a_vehicle_below_sucks_the_one_above_down_and_the_effect_decays_fast():
    below = BelowInteraction([VP] * 2, BelowInteractionSettings(), ENV)

    def on_upper(dz, lower_thrust=WEIGHT):
        pos = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0 - dz]])
        f, t = below.wrench(pos, np.zeros((2, 3)), LEVEL, np.array([WEIGHT, lower_thrust]), 0.0)
        np.testing.assert_array_equal(f[1], 0.0)  # nothing on the lower vehicle
        np.testing.assert_array_equal(t, 0.0)
        return f[0] / WEIGHT

    near, mid, far = on_upper(0.2), on_upper(0.3), on_upper(0.4)
    assert near[2] < 0.0 and abs(near[0]) < 1e-12
    # actuator-disc inflow at 0.2 m: 4.5 m/s (1 - 0.2 / 0.205) = 0.11 m/s -> 1.9 % thrust loss
    assert 0.01 < -near[2] < 0.03
    assert -far[2] < 0.3 * -near[2] and -mid[2] < 0.5 * -near[2]  # ~ 1 / d^2
    assert on_upper(0.2, lower_thrust=0.0)[2] == 0.0


def test_ground_effect_follows_cheeseman_bennett_and_is_capped():
    settings = GroundEffectSettings()
    ge = GroundEffect([VP], settings, floor_height_m=0.0)

    def gain(z):
        f, _ = ge.wrench(np.array([[0.0, 0.0, z]]), np.zeros((1, 3)), LEVEL[:1], [WEIGHT], 0.0)
        return 1.0 + f[0, 2] / WEIGHT

    h = 0.05 + settings.rotor_height_m
    assert gain(0.05) == pytest.approx(1.0 / (1.0 - (VP.rotor_radius_m / (4 * h)) ** 2))
    assert gain(0.0) > gain(0.02) > gain(0.1) > 1.0
    assert gain(1.0) - 1.0 < 1e-3
    capped = GroundEffect([VP], GroundEffectSettings(max_gain=1.05), floor_height_m=0.0)
    f, _ = capped.wrench(np.zeros((1, 3)), np.zeros((1, 3)), LEVEL[:1], [WEIGHT], 0.0)
    assert 1.0 + f[0, 2] / WEIGHT == pytest.approx(1.05)


class Updraft:
    """A user model: a constant upward force on the first vehicle; records its inputs."""

    def __init__(self, force_n):
        self.force_n = force_n
        self.calls = []

    def wrench(self, positions, velocities, rotations, thrusts, t_s):
        self.calls.append((positions.copy(), thrusts.copy(), t_s))
        forces = np.zeros_like(positions)
        forces[0, 2] = self.force_n
        return forces, np.zeros_like(positions)


def test_a_user_supplied_model_changes_the_motion():
    assert isinstance(Updraft(0.0), InteractionModel)
    still, pushed = Updraft(0.0), Updraft(0.1 * WEIGHT)
    plant_a = make_plant([(0.0, 0.0, 1.0)], [still])
    plant_b = make_plant([(0.0, 0.0, 1.0)], [pushed])
    a, _ = hover_flight(plant_a, 0.5)
    b, _ = hover_flight(plant_b, 0.5)
    za, zb = plant_a.true_state(a, "cf1")[2], plant_b.true_state(b, "cf1")[2]
    assert abs(za - 1.0) < 2e-3
    assert zb - 1.0 == pytest.approx(0.5 * 0.1 * 9.81 * 0.5**2, rel=0.1)
    positions, thrusts, t_s = pushed.calls[10]
    assert len(pushed.calls) == 250  # at aero_rate_hz = 500 for 0.5 s
    assert t_s == pytest.approx(10 / 500.0)
    assert thrusts[0] == pytest.approx(WEIGHT, rel=1e-3) and positions.shape == (1, 3)


def test_a_bad_user_model_is_reported_and_ignored():
    class Broken:
        def wrench(self, positions, velocities, rotations, thrusts, t_s):
            return np.full_like(positions, np.nan), np.zeros_like(positions)

    plant = make_plant([(0.0, 0.0, 1.0)], [Broken()])
    state, events = hover_flight(plant, 0.02)
    assert events and {e.kind for e in events} == {"bad_interaction"}
    assert np.isfinite(state.z).all()
    assert abs(plant.true_state(state, "cf1")[2] - 1.0) < 1e-3


def test_objects_without_a_wrench_method_are_refused():
    with pytest.raises(TypeError):
        make_plant([(0.0, 0.0, 1.0)], [object()])


def test_the_plant_sums_only_the_models_it_is_given():
    stack = [(0.0, 0.0, 1.2), (0.0, 0.0, 1.0)]
    bare, _ = hover_flight(make_plant(stack, []), 0.3)
    default_plant = make_plant(stack)
    early, _ = hover_flight(default_plant, 0.01)
    force, _ = default_plant.interaction_wrench(early)
    assert force[1, 2] < -0.2 * WEIGHT and force[0, 2] < 0.0  # suction on the top one
    dw, _ = hover_flight(default_plant, 0.3, early)
    assert abs(bare.z[1, 2] - 1.0) < 2e-3  # nothing pushes the lower vehicle
    assert dw.z[1, 2] < 1.0 - 0.05  # the truth downwash does (~0.36 of weight at 0.2 m)


def test_turbulence_modulates_the_pair_force_with_the_set_intensity_and_correlation():
    turb = TurbulenceSettings(intensity=0.25, lateral_intensity=0.1, correlation_time_s=0.05)
    plant = make_plant([(0.0, 0.0, 1.2), (0.0, 0.0, 0.9)], turbulence=turb)
    z = np.asarray(plant.initial_state(airborne=True).z).ravel()
    gusts = np.zeros(2 * 2 * GUST_CHANNELS)
    rng = np.random.default_rng(0)
    samples = []
    for _ in range(3000):  # 6 s of aero ticks at 500 Hz
        out, gusts, _ = plant.aero_function(z, gusts, rng.standard_normal(gusts.size))
        gusts = np.asarray(gusts).ravel()
        samples.append(np.asarray(out).reshape(2, A.width)[1, A["force"]])
    f = np.array(samples[200:])
    mean = TruthDownwash([VP] * 2, params.downwash("truth"), ENV).wrench(
        z.reshape(2, -1)[:, 0:3], np.zeros((2, 3)), LEVEL, [WEIGHT, WEIGHT], 0.0
    )[0][1]
    assert f[:, 2].mean() == pytest.approx(mean[2], rel=0.08)
    assert f[:, 2].std() / -mean[2] == pytest.approx(0.25, rel=0.2)
    assert f[:, 0].std() / -mean[2] == pytest.approx(0.1, rel=0.2)  # lateral part
    x = f[:, 2] - f[:, 2].mean()
    lag = 25  # 0.05 s at 500 Hz: autocorrelation exp(-1)
    rho = np.dot(x[:-lag], x[lag:]) / np.dot(x, x)
    assert rho == pytest.approx(np.exp(-1.0), abs=0.12)
