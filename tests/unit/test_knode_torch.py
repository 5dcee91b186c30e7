"""The torch training forms agree with the numpy / casadi forms the controllers fly."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from models import params  # noqa: E402
from models.downwash import flow_frame_np, pair_wrench_np  # noqa: E402
from models.integrators import rk4  # noqa: E402
from models.knode import architecture, from_arrays, init_residual  # noqa: E402
from models.nominal import f_nom_np  # noqa: E402
from models.rotation import quat_from_rotvec_np, rotation_np  # noqa: E402
from tools.knode.dataset import Samples  # noqa: E402
from tools.knode.one_step import Batch, OneStepModel  # noqa: E402
from tools.knode.physics_torch import dw_wrench_t, flow_frame_t  # noqa: E402
from tools.knode.torch_model import KnodeTorch  # noqa: E402

RNG = np.random.default_rng(5)
DW = params.downwash("controller")


def random_residual(arch_name):
    base = init_residual(architecture(arch_name), 0)
    arrays = {k: RNG.normal(scale=0.8, size=v.shape) for k, v in base.arrays().items()}
    return from_arrays(base.arch, arrays, [0.3, 0.05, 0.0], [0.1, 0.04, 0.3])


def random_pairs(n):
    p_top = RNG.normal(scale=0.2, size=(n, 3))
    p_low = p_top + np.c_[RNG.normal(scale=0.08, size=(n, 2)), -RNG.uniform(-0.1, 0.9, n)]
    v_low = RNG.normal(scale=0.4, size=(n, 3))
    q_top = quat_from_rotvec_np(RNG.normal(scale=0.3, size=(n, 3)))
    return p_low, v_low, p_top, q_top


def samples(x0, u, x1, p_top, v_top, q_top, mass, dt):
    """Samples with one source per row."""
    n = x0.shape[0]
    return Samples(
        t=np.zeros(n), vehicle=np.full(n, "low"), x0=x0, u=u, x1=x1,
        top_p=p_top[:, None], top_v=v_top[:, None], top_q=q_top[:, None],
        top_mask=np.ones((n, 1)), mass=np.full(n, mass), dt=np.full(n, dt),
        flight=np.full(n, "f"), has_rates=np.zeros(n, bool), thrust_bias_n=np.zeros(n),
    )  # fmt: skip


def t(a):
    return torch.as_tensor(np.asarray(a, dtype=float))


# torch, casadi and numpy evaluate tanh, exp and sqrt with different float64 kernels (SLEEF,
# libm, vectorised or not), each good to a few ulps; a few layers of them amplify that by the
# condition number of the expression, so elementwise relative bounds near zero crossings
# depend on the CPU. A formula error shows at the scale of the values themselves: compare
# every element against SCALE_RTOL times the largest magnitude of the expected array.
SCALE_RTOL = 1e-9


def assert_same_values(got, want, scale_rtol=SCALE_RTOL):
    """``got`` equals ``want`` to ``scale_rtol`` of the largest magnitude in ``want``."""
    want = np.asarray(want, dtype=float)
    scale = float(np.max(np.abs(want)))
    assert scale > 0.0, "comparing against an all-zero array tests nothing"
    np.testing.assert_allclose(got, want, rtol=0.0, atol=scale_rtol * scale)


@pytest.mark.parametrize("arch", ["hardware", "simulation"])
def test_torch_and_casadi_agree_to_1e_9(arch):
    residual = random_residual(arch)
    net = KnodeTorch(residual)
    mass = 0.034
    f = residual.casadi_function(DW, mass)
    p_low, v_low, p_top, q_top = random_pairs(200)
    ff = flow_frame_t(t(p_low), t(v_low), t(p_top), t(q_top), DW)
    acc = net.accel(ff, mass).detach().numpy()
    assert np.count_nonzero(np.linalg.norm(acc, axis=1) > 1e-3) > 60
    got = np.array([np.array(f(p_low[i], v_low[i], p_top[i], q_top[i])).ravel()
                    for i in range(len(p_low))])  # fmt: skip
    np.testing.assert_allclose(got, acc, rtol=0, atol=1e-9)
    assert_same_values(got, acc)
    ff_np = flow_frame_np(p_low, v_low, p_top, rotation_np(q_top), DW)
    torque = residual.torque_np(ff_np)
    if np.any(torque):  # the hardware architecture has no torque branch
        assert_same_values(net.torque(ff).detach().numpy(), torque)
    else:
        assert not np.any(net.torque(ff).detach().numpy())


def test_exported_residual_equals_the_torch_module():
    net = KnodeTorch(init_residual(architecture("simulation"), 4))
    with torch.no_grad():
        for p in net.parameters():
            p.add_(torch.as_tensor(RNG.normal(size=tuple(p.shape))))
    exported = net.to_residual({"seed": 4})
    p_low, v_low, p_top, q_top = random_pairs(50)
    ff = flow_frame_t(t(p_low), t(v_low), t(p_top), t(q_top), DW)
    ff_np = flow_frame_np(p_low, v_low, p_top, rotation_np(q_top), DW)
    assert_same_values(net.force(ff).detach().numpy(), exported.force_np(ff_np))


def test_torch_flow_frame_and_dw_match_numpy():
    p_low, v_low, p_top, q_top = random_pairs(200)
    ff = flow_frame_t(t(p_low), t(v_low), t(p_top), t(q_top), DW)
    ff_np = flow_frame_np(p_low, v_low, p_top, rotation_np(q_top), DW)
    for name in ("z", "r", "v_axial", "e1", "e3", "gate"):
        assert_same_values(getattr(ff, name).numpy(), getattr(ff_np, name))
    force, torque = dw_wrench_t(ff, DW)
    f_np, tau_np = pair_wrench_np(p_low, v_low, p_top, rotation_np(q_top), DW)
    assert np.count_nonzero(np.abs(f_np[:, 2]) > 1e-3) > 60
    assert_same_values(force.numpy(), f_np)
    assert_same_values(torque.numpy(), tau_np)


def test_one_step_matches_numpy_rk4_of_the_flown_model():
    """RK4 of f_nom + DW + residual with the source at constant velocity, both forms."""
    residual = random_residual("hardware")
    n, mass, dt = 20, 0.034, 0.01
    env = params.environment()
    p_low, v_low, p_top, q_top = random_pairs(n)
    x0 = np.c_[
        p_low, v_low, quat_from_rotvec_np(RNG.normal(scale=0.2, size=(n, 3))), np.zeros((n, 3))
    ]
    u = np.c_[RNG.uniform(0.2, 0.5, n), RNG.normal(scale=0.5, size=(n, 3))]
    v_top = RNG.normal(scale=0.3, size=(n, 3))
    s = samples(x0, u, x0, p_top, v_top, q_top, mass, dt)
    pred = {k: OneStepModel.build(k, KnodeTorch(residual)).step(Batch.of(s)).detach().numpy()
            for k in ("nominal", "dw", "knode_dw")}  # fmt: skip
    rot_top = rotation_np(q_top)
    for i in range(n):

        def f(aug, ui, i=i, with_dw=True, with_res=True):
            x, pt = aug[:10], aug[10:]
            a = np.zeros(3)
            if with_dw:
                a += pair_wrench_np(x[:3], x[3:6], pt, rot_top[i], DW)[0] / mass
            if with_res:
                a += residual.pair_accel_np(x[:3], x[3:6], pt, rot_top[i], DW, mass)
            return np.r_[f_nom_np(x, ui, mass, env.gravity_m_s2, a), v_top[i]]

        aug = np.r_[x0[i, :10], p_top[i]]
        for kind, kw in (("nominal", dict(with_dw=False, with_res=False)),
                         ("dw", dict(with_res=False)), ("knode_dw", {})):  # fmt: skip
            want = rk4(lambda a, b, kw=kw: f(a, b, **kw), aug, u[i], dt)[:10]
            assert_same_values(pred[kind][i], want)
    assert np.max(np.abs(pred["knode_dw"] - pred["dw"])) > 1e-7


def test_gradients_reach_every_weight():
    residual = init_residual(architecture("hardware"), 1)
    net = KnodeTorch(residual)
    n = 16
    p_low, v_low, p_top, q_top = random_pairs(n)
    x0 = np.c_[p_low, v_low, np.tile([0, 0, 0, 1.0], (n, 1)), np.zeros((n, 3))]
    u = np.c_[np.full(n, 0.33), np.zeros((n, 3))]
    s = samples(x0, u, x0 + 0.001, p_top, np.zeros((n, 3)), q_top, 0.034, 0.01)
    model = OneStepModel.build("knode_dw", net)
    for _ in range(2):  # the zero output layer first gets a gradient, then the hidden one
        loss = torch.sum((model.step(Batch.of(s)) - t(s.x1[:, :10])) ** 2)
        net.zero_grad()
        loss.backward()
        with torch.no_grad():
            for p in net.parameters():
                p.sub_(10.0 * p.grad)
    assert all(float(p.grad.abs().sum()) > 0 for p in net.parameters())
