"""The thrust effect of battery sag over a flight (``[plant.battery_sag]``), casadi form.

The cell is models.plant.battery's (open-circuit voltage E(soc) behind a resistance, loaded by
the rotors' power P(T)); this module writes the same relations in casadi so the compiled step
can drain the charge and limit the rotors every physics step:

    V = (E_eff + sqrt(E_eff^2 - 4 R P)) / 2,  E_eff = E - R I_idle,  I = (E - V) / R,
    soc' = soc - I dt / (3600 C)

(at the maximum-power point, E_eff^2 < 4 R P, V = E_eff / 2, as battery.reading). Rotor speed
goes with the voltage across the motor, thrust with its square, so:

- battery-compensated builds (motors.c, motorsCompensateBatteryVoltage: the PWM ratio is the
  voltage a thrust needs over the measured supply voltage, clamped at 1) deliver the commanded
  thrust until it needs more than the supply: each rotor is capped at
  THRUST_MAX min(1, V / V_full)^2, V_full = ``full_thrust_voltage_v`` the loaded voltage at
  which a full command still reaches THRUST_MAX (3.6 V: an assumption, to be measured with the
  firmware's battery test);
- uncompensated builds scale the PWM curve's thrust by (V / V_ref)^2 (V_ref the voltage the
  curve was identified at, ``reference_voltage_v``, an assumption).

The charge the 0.25 Ah cell gives over a 20 s flight is about 5 % of it, so over one flight
the sag under load (the bottom of a stack working at 1.6 x its weight draws twice the hover
power) matters more than the discharge.
"""

from __future__ import annotations

import casadi as ca

from models.plant.battery import BatteryParams
from models.plant.settings import BatterySagSettings


def open_circuit_sym(soc, params: BatteryParams):
    """E(soc) [V], linear between the table's points (battery.open_circuit_v)."""
    table = params.ocv_table_v
    x = ca.fmin(ca.fmax(soc, 0.0), 1.0) * (len(table) - 1)
    e = table[0]
    for k in range(len(table) - 1):
        e = e + (table[k + 1] - table[k]) * ca.fmin(ca.fmax(x - k, 0.0), 1.0)
    return e


def terminal_sym(soc, thrust_n, params: BatteryParams):
    """(terminal voltage [V], current [A]) at collective thrust ``thrust_n`` [N]."""
    e = open_circuit_sym(soc, params)
    r = params.internal_resistance_ohm
    t = ca.fmax(thrust_n, 0.0)
    power = t**1.5 / (2.0 * params.air_density_kg_m3 * params.disc_area_m2) ** 0.5
    power = power / params.efficiency
    if r == 0.0:
        return e, power / e + params.idle_current_a
    e_eff = e - r * params.idle_current_a
    disc = e_eff * e_eff - 4.0 * r * power
    v = ca.if_else(disc > 0.0, 0.5 * (e_eff + ca.sqrt(ca.fmax(disc, 0.0))), 0.5 * e_eff)
    return v, (e - v) / r


def sagged_rotors_sym(
    soc,
    thrust_n,
    rotor_target,
    full_thrust_n: float,
    compensated: bool,
    s: BatterySagSettings,
    dt: float,
    params: BatteryParams | None = None,
):
    """(rotor targets [N] the battery can give, soc after dt [s]) for the rotors' present
    collective thrust ``thrust_n`` and the targets the firmware and motors ask for."""
    params = params or BatteryParams()
    v, current = terminal_sym(soc, thrust_n, params)
    if compensated:
        cap = full_thrust_n * ca.fmin(v / s.full_thrust_voltage_v, 1.0) ** 2
        target = ca.fmin(rotor_target, cap)
    else:
        target = rotor_target * (v / s.reference_voltage_v) ** 2
    soc_next = ca.fmax(soc - current * dt / (3600.0 * params.capacity_ah), 0.0)
    return target, soc_next
