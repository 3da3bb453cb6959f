#!/usr/bin/env python3
"""The NumPy reference for `ipva bench`: the quarter car (ch. 3, eq. 3.2-3.6) stepped by
Euler-Maruyama with Gaussian increments, vectorized over realizations the way a careful
NumPy user would write it (one array per state, shape (R,)), on one core.

It is a benchmark, not a test: it prints realization-steps per second, to be set beside
`ipva bench --scheme em --noise gaussian --dt 0.001` run on the same machine in the same
session (the machines differ by up to 5x from one session to the next, so only the ratio
means anything). Like ipva's kernel it observes the nine quarter-car channels every
`sample_interval / dt` steps and histograms the angle.

    OMP_NUM_THREADS=1 python3 benches/numpy_quarter_car.py [--realizations 4096] [--seconds 5]

The base case is the model's defaults (table 3.1): eta 0.9, mu_r 0.1521, mu_g 0.0194511,
xi 0.02, xi_e 0.0337, u 0.14, v 4.4137, d 0.0806, v_c 0.
"""

import argparse
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--realizations", type=int, default=4096)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--sample-interval", type=float, default=0.1)
    ap.add_argument("--bins", type=int, default=180)
    args = ap.parse_args()

    eta, mu_r, mu_g, xi, xi_e, u, v, d = 0.9, 0.1521, 0.0194511, 0.02, 0.0337, 0.14, 4.4137, 0.0806
    coupling = mu_r * eta
    m11c = 1.0 + mu_g + mu_r * (eta * eta + 1.0)
    m12c = eta * eta * mu_r - mu_g
    m22 = eta * eta * mu_r + mu_g
    inv1pu = 1.0 / (1.0 + u)
    c11, c12, c22 = 2.0 * (xi + xi_e), -2.0 * xi_e, 2.0 * xi_e
    tire = u * v * v

    r, h = args.realizations, args.dt
    every = max(1, round(args.sample_interval / h))
    rng = np.random.default_rng(1)
    th, ph, s, thd, phd, usd = (np.zeros(r) for _ in range(6))
    sums = np.zeros((9, r))
    hist = np.zeros(args.bins, dtype=np.int64)
    scale = np.sqrt(d * h)

    def step(n):
        nonlocal th, ph, s, thd, phd, usd
        sin, cos = np.sin(ph), np.cos(ph)
        m11 = m11c + 2.0 * coupling * cos
        m12 = m12c + coupling * cos
        f1 = coupling * (2.0 * phd * thd + phd * phd) * sin - c11 * thd - c12 * phd - th
        f2 = -coupling * thd * thd * sin - c12 * thd - c22 * phd
        f3 = -tire * s
        a11 = m11 - inv1pu
        r1 = f1 - f3 * inv1pu
        inv = 1.0 / (a11 * m22 - m12 * m12)
        tha = (m22 * r1 - m12 * f2) * inv
        pha = (a11 * f2 - m12 * r1) * inv
        usa = (f3 - tha) * inv1pu
        if n % every == 0:
            gv = thd - phd
            sa = tha + usa
            sums[0] += thd * thd
            sums[1] += phd * phd
            sums[2] += usd * usd
            sums[3] += gv * gv
            sums[4] += sa * sa
            sums[5] += s * s
            sums[6] += -0.5 * (sa + 2.0 * xi * thd + th) * thd
            av, aa = thd + phd, tha + pha
            sums[7] += 0.5 * mu_r * (eta * eta * av * aa - eta * thd * phd * sin * av
                                     + eta * thd * cos * aa + eta * tha * cos * av + thd * tha)
            sums[8] += 0.5 * mu_g * gv * (tha - pha)
            hist[:] += np.bincount(((ph + np.pi) * (args.bins / (2 * np.pi))).astype(np.int64)
                                   .clip(0, args.bins - 1), minlength=args.bins)
        dw = scale * rng.standard_normal(r)
        th, ph, s = th + thd * h, ph + phd * h, s + usd * h - dw
        thd, phd, usd = thd + tha * h, phd + pha * h, usd + usa * h
        ph = (ph + np.pi) % (2 * np.pi) - np.pi

    # Warm up, then time whole blocks of steps until the budget is spent.
    for n in range(200):
        step(n)
    steps, started = 0, time.perf_counter()
    while time.perf_counter() - started < args.seconds:
        for n in range(1000):
            step(n)
        steps += 1000
    secs = time.perf_counter() - started
    rate = r * steps / secs
    print(f"numpy {np.__version__}: quarter car, em, gaussian, dt {h}, {r} realizations, "
          f"observed every {every} steps: {rate:.4e} realization-steps/s on one core")


if __name__ == "__main__":
    main()
