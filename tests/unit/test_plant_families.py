"""Plant families beyond the DW truth: delayed Gaussian wake, descent thrust loss, rotor drag.

Each casadi form (fused into the compiled step) against its separately written numpy form,
and what each must do physically."""

import dataclasses

import casadi as ca
import numpy as np
import pytest

from models import params
from models.plant import battery
from models.plant.battery import BatteryParams
from models.plant.battery_sag import terminal_sym
from models.plant.layout import A, Z
from models.plant.onboard_noise import gyro_sigma_np
from models.plant.plant import Plant
from models.plant.rotor_aero import (
    DescentInflow,
    RotorDrag,
    descent_loss_np,
    rotor_drag_np,
)
from models.plant.settings import (
    AmbientSettings,
    BatterySagSettings,
    BelowInteractionSettings,
    DescentInflowSettings,
    DownwashSettings,
    GroundEffectSettings,
    ImuSettings,
    PlantSettings,
    RotorDragSettings,
    TurbulenceSettings,
    WakeSettings,
)
from models.plant.vehicle import VehicleSpec
from models.plant.wake import DelayedWake, wake_constants, wake_force_np
from models.rotation import rotation_np

VP = params.crazyflie()
ENV = params.environment()
U_H = params.downwash("truth").jet.hover_induced_velocity_m_s
G = ENV.gravity_m_s2
HOVER = VP.mass_kg * G


def _random_team(rng, n=3):
    pos = rng.uniform(-0.15, 0.15, (n, 3)) + np.c_[np.zeros(n), np.zeros(n), -0.25 * np.arange(n)]
    vel = rng.uniform(-0.8, 0.8, (n, 3))
    rotvec = rng.uniform(-0.3, 0.3, (n, 3))
    quats = []
    for rv in rotvec:
        angle = np.linalg.norm(rv)
        axis = rv / angle
        quats.append(np.r_[axis * np.sin(angle / 2), np.cos(angle / 2)])
    rot = rotation_np(np.array(quats))
    thrust = rng.uniform(0.5, 1.6, n) * HOVER
    return pos, vel, rot, thrust


def _single_parity(model, one_np, seed: int, speed: float) -> None:
    """The casadi form of a one-vehicle model against its numpy form on random teams."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        pos, vel, rot, thrust = _random_team(rng)
        vel = vel * speed
        force, torque = model.wrench(pos, vel, rot, thrust, 0.0)
        expected = [one_np(vel[i], rot[i], thrust[i]) for i in range(len(pos))]
        np.testing.assert_allclose(force, expected, rtol=1e-9, atol=1e-12)
        assert np.all(torque == 0.0)


@pytest.mark.parametrize("delay", [True, False])
def test_wake_casadi_matches_numpy(delay):
    s = WakeSettings(transport_delay=delay)
    model = DelayedWake([VP] * 3, s, ENV, U_H)
    c = wake_constants(VP, ENV, U_H)
    rng = np.random.default_rng(4)
    for _ in range(20):
        pos, vel, rot, thrust = _random_team(rng)
        force, torque = model.wrench(pos, vel, rot, thrust, 0.0)
        expected = np.zeros((3, 3))
        for i in range(3):
            for j in range(3):
                if i != j:
                    expected[i] += wake_force_np(
                        pos[i], vel[i], pos[j], vel[j], rot[j], thrust[j], VP.mass_kg, s, c
                    )
        np.testing.assert_allclose(force, expected, rtol=1e-9, atol=1e-12)
        assert np.all(torque == 0.0)


def test_wake_pushes_down_below_only_and_follows_where_the_source_was():
    s, c = WakeSettings(), wake_constants(VP, ENV, U_H)
    level, still = np.eye(3), np.zeros(3)
    below = wake_force_np([0, 0, -0.3], still, [0, 0, 0], still, level, HOVER, VP.mass_kg, s, c)
    above = wake_force_np([0, 0, 0.3], still, [0, 0, 0], still, level, HOVER, VP.mass_kg, s, c)
    assert below[2] < -0.05 * HOVER and np.allclose(below[:2], 0.0) and np.all(above == 0.0)
    moving = np.array([0.4, 0.0, 0.0])  # the source flies +x: its wake trails behind it
    xs = np.linspace(-0.1, 0.05, 61)
    fz = [
        wake_force_np([x, 0, -0.3], moving, [0, 0, 0], moving, level, HOVER, VP.mass_kg, s, c)[2]
        for x in xs
    ]
    z, length = 0.3, s.decay_constant * s.source_diameter_m
    lag = 0.4 * (0.5 * z * z + length * z) / (U_H * length)
    assert abs(xs[int(np.argmin(fz))] - -lag) < 0.004  # strongest where the source was
    off = wake_force_np([0, 0, -0.3], still, [0, 0, 0], still, level, 0.0, VP.mass_kg, s, c)
    assert np.allclose(off, 0.0, atol=1e-6)  # motors off: no jet


def test_descent_loss_casadi_matches_numpy_and_peaks_in_the_vortex_ring_region():
    s = DescentInflowSettings(enabled=True)
    one = lambda v, rot, thrust: descent_loss_np(v, rot, thrust, VP, s, 1.225)  # noqa: E731
    _single_parity(DescentInflow([VP] * 3, s, ENV), one, seed=5, speed=8.0)  # up to v_i
    induced = np.sqrt(HOVER / (2 * 1.225 * 4 * np.pi * VP.rotor_radius_m**2))
    loss = [
        -descent_loss_np([0, 0, -mu * induced], np.eye(3), HOVER, VP, s, 1.225)[2] / HOVER
        for mu in (0.0, 0.8, 2.5)
    ]
    assert loss[0] < 0.01 and abs(loss[1] - s.max_loss) < 1e-9 and loss[2] < 0.01


def test_rotor_drag_casadi_matches_numpy_opposes_motion_and_grows_with_thrust():
    s = RotorDragSettings(enabled=True)
    one = lambda v, rot, thrust: rotor_drag_np(v, rot, thrust, VP, s, G)  # noqa: E731
    _single_parity(RotorDrag([VP] * 3, s, G), one, seed=6, speed=1.0)
    v = np.array([0.4, 0.0, 0.0])
    hover = rotor_drag_np(v, np.eye(3), HOVER, VP, s, G)
    hard = rotor_drag_np(v, np.eye(3), 1.6 * HOVER, VP, s, G)
    assert hover[0] == pytest.approx(-0.4 * s.at_hover_n_per_m_s[0])
    assert hard[0] / hover[0] == pytest.approx(np.sqrt(1.6))


def test_the_plant_selects_the_family_by_name_and_flies_it():
    settings = PlantSettings(
        backend="vm",
        downwash=DownwashSettings(model="delayed_wake"),
        turbulence=TurbulenceSettings(enabled=False),
        descent_inflow=DescentInflowSettings(enabled=True),
        rotor_drag=RotorDragSettings(enabled=True),
    )
    specs = [VehicleSpec("top", VP, None, (0, 0, 1.3)), VehicleSpec("low", VP, None, (0, 0, 1.0))]
    plant = Plant(settings, specs)
    kinds = {type(m) for m in plant.default_interactions()}
    assert {DelayedWake, DescentInflow, RotorDrag} <= kinds
    only_wake = dataclasses.replace(
        settings,
        below=BelowInteractionSettings(enabled=False),
        ground_effect=GroundEffectSettings(enabled=False),
        descent_inflow=DescentInflowSettings(),
        rotor_drag=RotorDragSettings(),
    )
    plant = Plant(only_wake, specs)
    state = plant.initial_state(airborne=True)
    state, _ = plant.step(state, {}, 0.001)  # one aero evaluation at t = 0
    force, _ = plant.interaction_wrench(state)
    x = plant.true_states(state)
    c = wake_constants(VP, ENV, U_H)
    thrust0 = HOVER  # airborne start: hover thrust at the aero tick
    expected = wake_force_np(
        [0, 0, 1.0], np.zeros(3), [0, 0, 1.3], np.zeros(3), np.eye(3), thrust0, VP.mass_kg,
        settings.wake, c,
    )  # fmt: skip
    assert force[1, 2] == pytest.approx(expected[2], rel=1e-3)
    assert force[1, 2] < -0.05 * HOVER and force[0, 2] == 0.0
    assert np.all(np.isfinite(x))
    dw = Plant(dataclasses.replace(settings, downwash=DownwashSettings()), specs)
    assert DelayedWake not in {type(m) for m in dw.default_interactions()}


def test_battery_sag_casadi_matches_the_battery_model():
    cell = BatteryParams()
    soc, thrust = ca.SX.sym("soc"), ca.SX.sym("t")
    v, i = terminal_sym(soc, thrust, cell)
    f = ca.Function("terminal", [soc, thrust], [v, i])
    for s in (0.05, 0.33, 0.8, 1.0):
        for t in (0.0, 0.33, 0.53, 0.66):
            got = [float(x) for x in f(s, t)]
            want = battery.reading(battery.BatteryState(s), t, cell)
            assert got == pytest.approx([want.terminal_v, want.current_a], rel=1e-12)


def _hover_soc_and_thrust(sag: BatterySagSettings, mass_kg: float, seconds: float):
    settings = PlantSettings(
        backend="vm", turbulence=TurbulenceSettings(enabled=False), battery_sag=sag
    )
    vp = dataclasses.replace(VP, mass_kg=mass_kg)
    plant = Plant(settings, [VehicleSpec("cf1", vp, None, (0, 0, 1.0))])
    state = plant.initial_state(airborne=True)
    state, _ = plant.step(state, {}, seconds)
    soc = float(state.z[0, Z.index("soc")])
    return soc, float(plant.rotor_thrusts(state).sum()), float(plant.true_states(state)[0, 5])


def test_battery_sag_drains_the_cell_and_caps_the_rotors():
    sag = BatterySagSettings(enabled=True, initial_soc=0.5)
    soc, thrust, _ = _hover_soc_and_thrust(sag, VP.mass_kg, 0.4)
    load = battery.reading(battery.BatteryState(0.5), HOVER)
    drained = load.current_a * 0.4 / 3600.0 / BatteryParams().capacity_ah
    assert 0.5 - soc == pytest.approx(drained, rel=0.05)
    assert thrust == pytest.approx(HOVER, rel=1e-3)  # hover: the cap does not bind
    off_soc, _, _ = _hover_soc_and_thrust(BatterySagSettings(), VP.mass_kg, 0.4)
    assert off_soc == 1.0
    # a heavy vehicle near full thrust on a low cell: the sagged voltage caps the rotors
    heavy = 0.6 / G
    low = BatterySagSettings(enabled=True, initial_soc=0.05)
    _, capped, vz = _hover_soc_and_thrust(low, heavy, 0.3)
    v = battery.reading(battery.BatteryState(0.05), 0.6).terminal_v
    assert v < low.full_thrust_voltage_v and capped < 0.6 * 0.98 and vz < 0.0


def _hover_samples(settings: PlantSettings, seconds: float):
    """(aero rows per aero tick (k, 1, A.width), true states) of one vehicle hovering."""
    plant = Plant(settings, [VehicleSpec("cf1", VP, None, (0, 0, 1.0))])
    state = plant.initial_state(airborne=True)
    rows, states = [], []
    for _ in range(round(seconds * settings.aero_rate_hz)):
        state, _ = plant.step(state, {}, state.t_s + 1.0 / settings.aero_rate_hz)
        rows.append(np.array(state.aero))
        states.append(plant.true_states(state)[0])
    return np.array(rows), np.array(states)


def test_gyro_noise_has_its_standard_deviation_and_reaches_the_rate_loop():
    imu = ImuSettings(enabled=True)
    quiet = TurbulenceSettings(enabled=False)
    rows, states = _hover_samples(PlantSettings(backend="vm", turbulence=quiet, imu=imu), 1.0)
    gyro = rows[:, 0, A["gyro"]]
    expected = gyro_sigma_np(HOVER, HOVER, imu)  # thrust stays near hover
    assert np.std(gyro) == pytest.approx(expected, rel=0.1)
    assert abs(np.mean(gyro)) < 0.2 * expected
    assert np.abs(states[:, 10:13]).max() > 1e-3  # the vehicle shakes with it
    rows, states = _hover_samples(PlantSettings(backend="vm", turbulence=quiet), 0.2)
    assert np.all(rows[:, 0, A["gyro"]] == 0.0) and np.abs(states[:, 10:13]).max() < 1e-6


def test_ambient_air_is_an_ou_force_of_its_size_and_correlation_time():
    ambient = AmbientSettings(enabled=True, force_n=0.003, correlation_time_s=0.02)
    quiet = TurbulenceSettings(enabled=False)
    settings = PlantSettings(
        backend="vm", turbulence=quiet, ambient=ambient, ground_effect=GroundEffectSettings(False)
    )
    rows, _ = _hover_samples(settings, 2.0)
    force = rows[50:, 0, A["force"]]  # past the start from zero
    assert np.std(force) == pytest.approx(ambient.force_n, rel=0.15)
    lag = np.mean([np.corrcoef(force[:-1, k], force[1:, k])[0, 1] for k in range(3)])
    assert lag == pytest.approx(np.exp(-1.0 / (500.0 * ambient.correlation_time_s)), abs=0.05)
