"""The arm's compiled tick against the same tick written with the NumPy laws, on inputs laid
out as libfranka hands them over (column-major lists); no robot needed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from assemblylearn.control.impedance import damping_matrix, gain_matrix
from assemblylearn.control.kernel import FORCE, NONFINITE, OK, STOP
from assemblylearn.franka.kernel import franka_tick, numpy_tick
from assemblylearn.seam import rotations

N = 6


def _case(rng: np.random.Generator, shaped: bool) -> dict:
    jac = rng.normal(size=(6, 7))
    b = rng.normal(size=(7, 7))
    b = b @ b.T + 7 * np.eye(7)
    sp_pos = 0.5 + 0.01 * rng.normal(size=(N, 3))
    sp_quat = rotations.quat_from_rotvec(0.3 * rng.normal(size=(N, 3)))
    k = 3
    rot = rotations.quat_wxyz_to_matrix(rotations.quat_multiply(
        rotations.quat_from_rotvec(0.05 * rng.normal(size=3)), sp_quat[k]))
    tee = np.eye(4)
    tee[:3, :3], tee[:3, 3] = rot, sp_pos[k] + 0.002 * rng.normal(size=3)
    stiff = rng.uniform(500, 3000, size=6)
    mass = np.diag(rng.uniform(1, 5, size=6))
    damp = damping_matrix(mass, stiff)
    return dict(k=k, o_t_ee=tee.T.ravel().copy(), jac_cm=jac.T.ravel().copy(),
                mass_cm=b.T.ravel().copy(), cor=rng.normal(size=7), q=rng.normal(size=7),
                dq=rng.normal(size=7), jac_prev=jac + 1e-4 * rng.normal(size=(6, 7)),
                sp_pos=sp_pos, sp_quat=sp_quat, sp_vel=rng.normal(size=(N, 6)),
                sp_acc=rng.normal(size=(N, 6)), stiff=stiff,
                gains=gain_matrix(stiff, damp, mass) if shaped else gain_matrix(stiff, damp),
                q_post=rng.normal(size=7))


def _compiled(c: dict, shaped: bool, dt: float, *, limit: float = 1e9,
              stop: np.ndarray | None = None, j: int = 1) -> tuple[int, dict]:
    out = dict(jj=np.zeros((12, 7)), jac_prev=c["jac_prev"].copy(), jbinv=np.zeros((6, 7)),
               chol=np.zeros((7, 7)), xpos=np.zeros(3), xmat=np.zeros(9), tau=np.zeros(7),
               log_x=np.zeros((N, 7)), log_tau=np.zeros((N, 7)), log_q=np.zeros((N, 7)),
               log_dq=np.zeros((N, 7)))
    stop = np.array([math.inf, -math.inf, N]) if stop is None else stop
    code = franka_tick(c["k"], j, dt, shaped, c["o_t_ee"], c["jac_cm"], c["mass_cm"], c["cor"],
                       c["q"], c["dq"], out["jj"], out["jac_prev"], out["jbinv"], out["chol"],
                       out["xpos"], out["xmat"], c["sp_pos"],
                       np.ascontiguousarray(rotations.quat_conjugate(c["sp_quat"])),
                       c["sp_vel"], c["sp_acc"], c["gains"], c["q_post"], 10.0, 2.0, out["tau"],
                       out["log_x"], out["log_tau"], out["log_q"], out["log_dq"], c["stiff"],
                       limit, stop)
    return code, out


@pytest.mark.parametrize("shaped", [True, False])
def test_the_compiled_tick_equals_the_numpy_laws(shaped: bool) -> None:
    rng = np.random.default_rng(5)
    for trial in range(20):
        c = _case(rng, shaped)
        dt = 0.001 if trial % 3 else 0.002  # a late tick: two milliseconds
        code, out = _compiled(c, shaped, dt, j=2)
        tau, pos, quat, jac = numpy_tick(c["k"], dt, shaped, c["o_t_ee"], c["jac_cm"],
                                         c["mass_cm"], c["cor"], c["q"], c["dq"], c["jac_prev"],
                                         c["sp_pos"], c["sp_quat"], c["sp_vel"], c["sp_acc"],
                                         c["gains"], c["q_post"], 10.0, 2.0)
        assert code == OK
        assert np.allclose(out["tau"], tau, rtol=1e-9, atol=1e-9)
        # logged at its own row, J handed on to the next tick
        assert np.allclose(out["log_x"][2, :3], pos) and np.allclose(out["log_tau"][2], tau)
        assert abs(abs(float(out["log_x"][2, 3:] @ quat)) - 1.0) < 1e-12
        assert np.allclose(out["log_q"][2], c["q"]) and np.allclose(out["log_dq"][2], c["dq"])
        assert np.allclose(out["jac_prev"], jac) and not out["log_x"][1].any()
        b = c["mass_cm"].reshape(7, 7)
        assert np.allclose(out["jbinv"], np.linalg.solve(b, jac.T).T, atol=1e-12)


def test_the_tick_reports_force_stop_and_non_finite_states() -> None:
    rng = np.random.default_rng(9)
    c = _case(rng, True)
    x, xd = c["o_t_ee"][12:15], c["sp_pos"][c["k"]]
    f = float(np.linalg.norm(c["stiff"][:3] * (xd - x)))
    assert _compiled(c, True, 0.001, limit=0.99 * f)[0] == FORCE
    assert _compiled(c, True, 0.001, limit=1.01 * f)[0] == OK
    press = float(c["stiff"][2] * (x[2] - xd[2]))  # −f̂_z
    assert _compiled(c, True, 0.001, stop=np.array([press - 1e-9, -math.inf, 0]))[0] == STOP
    assert _compiled(c, True, 0.001, stop=np.array([press - 1e-9, -math.inf, 4]))[0] == OK
    assert _compiled(c, True, 0.001, stop=np.array([math.inf, x[2] + 1e-6, 3]))[0] == STOP
    c["dq"][4] = math.nan
    code, out = _compiled(c, True, 0.001)
    assert code == NONFINITE and np.allclose(out["tau"], c["cor"])  # nothing non-finite sent


def test_the_first_tick_has_no_jdot_and_the_warm_up_compiles_every_signature() -> None:
    """dt = 0 (libfranka's first tick, or a repeated one): J̇ is zero, not a division by
    zero; and ``warm_tick`` leaves nothing to compile for the loop's own argument types."""
    from assemblylearn.franka.kernel import warm_tick

    c = _case(np.random.default_rng(1), True)
    code, out = _compiled(c, True, 0.0)
    assert code == OK and not out["jj"][6:].any() and np.all(np.isfinite(out["tau"]))
    warm_tick()
    before = len(franka_tick.signatures)
    warm_tick()
    _compiled(c, True, 0.001)
    assert len(franka_tick.signatures) == before
