"""The Table 2 controller, full chain, tracking command steps on a small flexible mirror (study §11 spec)."""

import numpy as np
import scipy.linalg

from activemirror.control import MirrorController, table2


def test_table2_controller_meets_the_200nm_spec_on_a_chain_mirror():
    # plant: 7 lumped masses of 0.12 kg (a petal actuator's share) on a spring chain, 0.5 % modal damping,
    # integrated exactly (matrix exponential) over both force pieces of every sample
    n, m, xi = 7, 0.12, 0.005
    k = 300 * np.eye(n) - 100 * (np.eye(n, k=1) + np.eye(n, k=-1))
    k[0, 0] = k[-1, -1] = 200.0
    lam, phi = scipy.linalg.eigh(k, m * np.eye(n))  # mass-normalised modes
    w = np.sqrt(lam)
    a = np.zeros((2 * n, 2 * n))
    b = np.zeros((2 * n, n))
    for i in range(n):
        a[2 * i, 2 * i + 1] = 1.0
        a[2 * i + 1, 2 * i], a[2 * i + 1, 2 * i + 1] = -w[i] ** 2, -2 * xi * w[i]
        b[2 * i + 1] = phi[:, i]
    preset = table2(4000)
    dt = preset.dt_s
    big = np.zeros((3 * n, 3 * n))
    big[: 2 * n, : 2 * n], big[: 2 * n, 2 * n:] = a, b
    e = scipy.linalg.expm(big * dt / 2)  # τ = dt/2 (§11)
    prop, gam = e[: 2 * n, : 2 * n], e[: 2 * n, 2 * n:]
    rng = np.random.default_rng(0)
    c = MirrorController(preset.config, dt, rng, np.zeros(n, int), stiffness_n_per_m=k)
    x = np.zeros(2 * n)
    steps = round(1 / (preset.command_hz * dt))  # 2000 samples per 0.5 s command step
    for j in range(3):
        p_req = rng.uniform(-2e-6, 2e-6, n)
        err = []
        for i in range(steps):
            t = (j * steps + i) * dt
            if i == 0:
                c.command(t, p_req)
            s = phi @ x[0::2]
            out = c.step(t, s)
            assert np.abs(out.force_n).max() <= 0.2
            x = prop @ (prop @ x + gam @ out.force_held_n) + gam @ out.force_n
            err.append(s - p_req)
        settled = np.array(err[-steps // 5:])  # last 20 % of the command step
        # §11: the requested precision at the end of each command step is ±200 nm
        assert np.abs(settled).max() < 200e-9
