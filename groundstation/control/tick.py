"""The per-tick function: everything one control tick computes, as one casadi function
(compiled once, called through preallocated numpy buffers: numpy in, numpy out).

In order, inside the function:

1. **L1** (L1 variants, when ``fresh``): the update of groundstation/control/l1.py on the
   measured velocity and attitude with the previous command's thrust.
2. **Delay compensation**: the measured state carried forward by ``age_s`` (its age plus the
   command latency) with one RK4 step of the nominal model under the previous command and
   the previous modelled accelerations plus the L1 estimate; the quaternion renormalised.
   Not on the floor (settings ``floor_z_m + floor_margin_m``): a resting vehicle neither
   tilts nor moves under the command, and carrying it forward as if it did turned the rate
   commands into an oscillation between their bounds that kept the thrust from lifting it.
   For the same reason a resting vehicle's first input has its body rates bounded to zero
   (OcpBuilder.qp_terms).
3. **Neighbours**: of the ``capacity`` neighbour rows (a row with a non-finite entry is
   unknown), the ``max_neighbours`` closest to the measured position (ties by slot), each
   carried forward by ``age_s`` at constant velocity, packed with presence 1; empty slots get
   presence 0.
4. **Parameters**: the reference over the horizon, the yaw reference, the L1 estimate and the
   neighbours in the layout of groundstation/control/ocp.py (``ParamLayout``).
5. **Warm start**: the previous plan shifted by ``phi`` steps, or the input reference rolled
   out from the state: with ``cold``, and as a reset when a state quaternion of the shifted
   plan is off the unit sphere (``PLAN_QUAT_TOL``). A real-time iteration linearises around
   its last iterate; when the vehicle cannot follow the plan (held on the floor, thrust at
   its bound) the iterates drifted off the attitude manifold and the rates were pinned at
   their bounds, and a plan rolled out through the model is consistent again.
6. **QP and solve**: the Gauss-Newton QP terms and the clamped KKT solve with the given clamp
   vector (groundstation/control/kkt.py), with its certificate.

Inputs (``TICK_IN``) and outputs (``TICK_OUT``) are flat float64 vectors; ``scal`` holds
``SCALARS``; ``info`` is [changes, finite, reset, defect] (finite: state, reference, yaw and
estimate are all finite; reset: the warm start was the cold start; defect: the largest
dynamics defect of the warm start, which groundstation/control/mpc.py uses to reset it).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from groundstation.control.kkt import ClampedKkt
from groundstation.control.l1 import L1_FIELDS, L1_SIZE, L1Adaptation
from groundstation.control.ocp import OcpBuilder
from models.integrators import rk4
from models.nominal import f_nom_ca
from models.rotation import body_z_components
from models.state import NU, NX, POS, QUAT, VEL

SCALARS = ("phi", "cold", "age_s", "yaw_rad", "t_meas_s", "fresh")
TICK_IN = ("w_prev", "scal", "x", "u_last", "a_prev", "l1", "nb", "ref", "clamp")
TICK_OUT = (
    "w",
    "info",
    "a_model",
    "u_ref",
    "a_sigma",
    "l1_out",
    "clamp_next",
    "g",
    "a",
    "gap",
    "lbx",
    "ubx",
    "lo",
    "hi",
    "r0",
    "w_bar",
)
_BIG = 1e300  # anything larger in magnitude is treated as non-finite
PLAN_QUAT_TOL = 0.1  # | |q|^2 - 1 | of a warm-start state beyond which the plan is reset


def finite(v) -> ca.MX:
    """1 when every entry of v is finite (NaN and inf fail |v| < 1e300)."""
    return ca.mmin(ca.fabs(v) < _BIG) if v.numel() else ca.MX(1)


class TickBuilder:
    """Builds the per-tick function of one controller."""

    def __init__(self, ocp: OcpBuilder, l1: L1Adaptation | None, capacity: int = 8) -> None:
        self.ocp = ocp
        self.l1 = l1
        self.capacity = capacity
        self.kkt = ClampedKkt(ocp)

    def prediction_function(self) -> ca.Function:
        """(x, u, a_ext, age) -> x carried forward by age [s] (unchanged for age <= 0)."""
        model = self.ocp.model
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
        a_ext, age = ca.SX.sym("a_ext", 3), ca.SX.sym("age")

        def f(xx, uu):
            return f_nom_ca(xx, uu, model.mass_kg, model.gravity_m_s2, a_ext)

        x_new = rk4(f, x, u, age)
        x_new = ca.vertcat(x_new[:6], x_new[QUAT] / ca.norm_2(x_new[QUAT]))
        return ca.Function("predict", [x, u, a_ext, age], [ca.if_else(age > 0, x_new, x)])

    def neighbour_function(self) -> ca.Function:
        """(rows (10 C), own position, age) -> the max_neighbours closest known rows carried
        forward by age, each [p, v, q, presence] (11 M)."""
        c, m_out = self.capacity, self.ocp.layout.max_neighbours
        rows, own_p, age = ca.SX.sym("nb", NX * c), ca.SX.sym("p", 3), ca.SX.sym("age")
        known, dist, clean = [], [], []
        for i in range(c):
            row = rows[NX * i : NX * (i + 1)]
            ok = ca.mmin(ca.fabs(row) < _BIG)
            known.append(ok)
            dp = row[POS] - own_p
            dist.append(ca.if_else(ok, ca.dot(dp, dp), _BIG))
            clean.append(ca.if_else(ok, row, ca.DM.zeros(NX)))
        out = []
        carry = ca.fmax(age, 0.0)
        for slot in range(m_out):
            row, present = ca.DM.zeros(NX), 0
            for i in range(c):
                rank = sum(
                    (dist[j] < dist[i]) + (j < i) * (dist[j] == dist[i]) for j in range(c) if j != i
                )
                chosen = known[i] * (rank == slot)
                row = row + ca.if_else(chosen, clean[i], ca.DM.zeros(NX))
                present = present + chosen
            out += [row[POS] + carry * row[VEL], row[VEL], row[QUAT], present]
        flat = ca.vertcat(*out) if out else ca.SX(0, 1)
        return ca.Function("neighbours", [rows, own_p, age], [flat])

    def build(self) -> ca.Function:
        ocp, n = self.ocp, self.ocp.n_stages
        w_prev, scal = ca.MX.sym("w_prev", ocp.n_w), ca.MX.sym("scal", len(SCALARS))
        x_meas, u_last = ca.MX.sym("x", NX), ca.MX.sym("u_last", NU)
        a_prev, l1_in = ca.MX.sym("a_prev", 3), ca.MX.sym("l1", L1_SIZE)
        nb, ref = ca.MX.sym("nb", NX * self.capacity), ca.MX.sym("ref", 6 * (n + 1))
        clamp = ca.MX.sym("clamp", len(ocp.clamp_start()))
        phi, cold, age, yaw, t_meas, fresh = (scal[i] for i in range(len(SCALARS)))

        l1_new, a_sigma = l1_in, ca.MX.zeros(3)
        if self.l1 is not None:
            quat = [x_meas[QUAT.start + i] for i in range(4)]
            body_z = ca.vertcat(*body_z_components(quat))
            adapt = self._l1_function()(l1_in, t_meas, x_meas[POS], x_meas[VEL], body_z, u_last)
            l1_new = ca.if_else(fresh * finite(x_meas) > 0.5, adapt, l1_in)
            a_sigma = -l1_new[L1_FIELDS["u_sigma"]]

        st = ocp.settings
        resting = x_meas[2] <= st.floor_z_m + st.floor_margin_m  # the floor holds it there
        age_own = ca.if_else(resting, 0.0, age)
        x0 = self.prediction_function()(x_meas, u_last, a_prev + a_sigma, age_own)
        rows = self.neighbour_function()(nb, x_meas[POS], age)
        p = ca.vertcat(ref, yaw, a_sigma, rows)
        ok_in = finite(ca.vertcat(x0, ref, yaw, a_sigma))

        u_ref_cold = ocp.u_ref(ocp.interaction_function()(x0, p) + a_sigma)
        w_cold = ocp.cold_start(x0, p, u_ref_cold)
        shifted = ocp.shift(w_prev, phi)
        reset = ca.logic_or(cold > 0.5, self._off_manifold(shifted))
        w_bar = ca.if_else(reset, w_cold, shifted, True)
        warm_clamp = ca.if_else(reset, ca.DM(ocp.clamp_start()), clamp)
        qp = ocp.qp_terms(w_bar, x0, p, resting)
        d, clamp_next, changes = self.kkt.solve(
            qp["a"], qp["g"], qp["r0"], qp["gap"], qp["lo"], qp["hi"], warm_clamp
        )
        if self.l1 is not None:  # the model's interaction at this measurement (L1 predictor)
            a_slot = L1_FIELDS["a_model"]
            recorded = ca.vertcat(l1_new[: a_slot.start], qp["a_model"], l1_new[a_slot.stop :])
            l1_new = ca.if_else(fresh * finite(x_meas) > 0.5, recorded, l1_new)
        outputs = {
            "w": w_bar + d,
            "info": ca.vertcat(changes, ok_in, reset, ca.mmax(ca.fabs(qp["gap"][: n * NX]))),
            "a_model": qp["a_model"],
            "u_ref": qp["u_ref"],
            "a_sigma": a_sigma,
            "l1_out": l1_new,
            "clamp_next": clamp_next,
            **{k: qp[k] for k in ("g", "a", "gap", "lbx", "ubx", "lo", "hi", "r0")},
            "w_bar": w_bar,
        }
        inputs = [w_prev, scal, x_meas, u_last, a_prev, l1_in, nb, ref, clamp]
        return ca.Function(
            "tick", inputs, [outputs[k] for k in TICK_OUT], list(TICK_IN), list(TICK_OUT)
        )

    def _off_manifold(self, w):
        """1 when a state quaternion of plan w has left the unit sphere by more than
        ``PLAN_QUAT_TOL`` (a real-time iterate gone astray)."""
        stride = NX + NU
        norms = [
            ca.sumsqr(w[k * stride + QUAT.start : k * stride + QUAT.stop])
            for k in range(self.ocp.n_stages + 1)
        ]
        return ca.mmax(ca.fabs(ca.vertcat(*norms) - 1.0)) > PLAN_QUAT_TOL

    def _l1_function(self) -> ca.Function:
        return self.l1.update_function()


class Buffers:
    """A casadi function bound to numpy arrays once: ``call()`` evaluates in place.

    ``arrays[name]`` is the array of each input and output (flat float64, the function's
    nonzeros); an input may share the array of another function's output (zero copy)."""

    def __init__(self, fn: ca.Function, shared: dict[str, np.ndarray] | None = None) -> None:
        self.fn = fn
        self.arrays: dict[str, np.ndarray] = {}
        self._buffer, self.call = fn.buffer()
        shared = shared or {}
        for k in range(fn.n_in()):
            name = fn.name_in(k)
            arr = shared.get(name)
            if arr is None:
                arr = np.zeros(fn.nnz_in(k))
            self._bind(arr, fn.nnz_in(k), name)
            self._buffer.set_arg(k, memoryview(arr))
        for k in range(fn.n_out()):
            arr = np.zeros(fn.nnz_out(k))
            self._bind(arr, fn.nnz_out(k), fn.name_out(k))
            self._buffer.set_res(k, memoryview(arr))

    def _bind(self, arr: np.ndarray, size: int, name: str) -> None:
        if arr.dtype != np.float64 or not arr.flags.c_contiguous or arr.size != size:
            raise ValueError(f"{self.fn.name()}.{name}: need {size} contiguous float64 values")
        self.arrays[name] = arr

    def stats(self) -> dict:
        return self._buffer.stats()
