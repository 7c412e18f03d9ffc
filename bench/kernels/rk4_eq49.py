"""Benchmark kernel: one RK4 step of eq. (49), plain annotated Python (floats, tuples).

Not used by fomav: ``bench/bench_compilers.py`` compiles this one file with
each candidate tool (Cython, mypyc, numba) to choose the compiler of the
per-step core by measurement. The model fomav flies is sim/model.py.
"""

from math import cos, sin


def acc(vx: float, vy: float, vz: float, phi: float, th: float, psi: float, dphi: float,
        dth: float, dpsi: float, t: float, tp: float, tq: float, tr: float, om: float,
        c: tuple[float, ...]) -> tuple[float, float, float, float, float, float]:
    ax, ay, az, gx, gy, kf, kt, ks, ijx, ijy, ijz, kx, ky, kz, im, g = c
    cf, sf, ct, st, cs, ss = cos(phi), sin(phi), cos(th), sin(th), cos(psi), sin(psi)
    tm = t * im
    return (-kx * vx + (cf * st * cs + sf * ss) * tm,
            -ky * vy + (cf * st * ss - sf * cs) * tm,
            -kz * vz - g + cf * ct * tm,
            dth * dpsi * ax - gx * om * dth - kf * dphi * abs(dphi) + ijx * tp,
            dphi * dpsi * ay + gy * om * dphi - kt * dth * abs(dth) + ijy * tq,
            dphi * dth * az - ks * dpsi * abs(dpsi) + ijz * tr)


def rk4(s: tuple[float, ...], h: float, u: tuple[float, ...],
        c: tuple[float, ...]) -> tuple[float, ...]:
    x, y, z, v0, v1, v2, e0, e1, e2, r0, r1, r2 = s
    t, tp, tq, tr, om = u
    h2 = 0.5 * h
    a1 = acc(v0, v1, v2, e0, e1, e2, r0, r1, r2, t, tp, tq, tr, om, c)
    b0, b1, b2 = v0 + h2 * a1[0], v1 + h2 * a1[1], v2 + h2 * a1[2]
    q0, q1, q2 = r0 + h2 * a1[3], r1 + h2 * a1[4], r2 + h2 * a1[5]
    a2 = acc(b0, b1, b2, e0 + h2 * r0, e1 + h2 * r1, e2 + h2 * r2, q0, q1, q2, t, tp, tq, tr,
             om, c)
    d0, d1, d2 = v0 + h2 * a2[0], v1 + h2 * a2[1], v2 + h2 * a2[2]
    p0, p1, p2 = r0 + h2 * a2[3], r1 + h2 * a2[4], r2 + h2 * a2[5]
    a3 = acc(d0, d1, d2, e0 + h2 * q0, e1 + h2 * q1, e2 + h2 * q2, p0, p1, p2, t, tp, tq, tr,
             om, c)
    f0, f1, f2 = v0 + h * a3[0], v1 + h * a3[1], v2 + h * a3[2]
    w0, w1, w2 = r0 + h * a3[3], r1 + h * a3[4], r2 + h * a3[5]
    a4 = acc(f0, f1, f2, e0 + h * p0, e1 + h * p1, e2 + h * p2, w0, w1, w2, t, tp, tq, tr,
             om, c)
    h6 = h / 6.0
    return (x + h6 * (v0 + 2.0 * (b0 + d0) + f0), y + h6 * (v1 + 2.0 * (b1 + d1) + f1),
            z + h6 * (v2 + 2.0 * (b2 + d2) + f2),
            v0 + h6 * (a1[0] + 2.0 * (a2[0] + a3[0]) + a4[0]),
            v1 + h6 * (a1[1] + 2.0 * (a2[1] + a3[1]) + a4[1]),
            v2 + h6 * (a1[2] + 2.0 * (a2[2] + a3[2]) + a4[2]),
            e0 + h6 * (r0 + 2.0 * (q0 + p0) + w0), e1 + h6 * (r1 + 2.0 * (q1 + p1) + w1),
            e2 + h6 * (r2 + 2.0 * (q2 + p2) + w2),
            r0 + h6 * (a1[3] + 2.0 * (a2[3] + a3[3]) + a4[3]),
            r1 + h6 * (a1[4] + 2.0 * (a2[4] + a3[4]) + a4[4]),
            r2 + h6 * (a1[5] + 2.0 * (a2[5] + a3[5]) + a4[5]))


def steps(n: int, s: tuple[float, ...], u: tuple[float, ...],
          c: tuple[float, ...]) -> tuple[float, ...]:
    """``n`` steps of 1 ms in one call (a whole stage compiled as one call)."""
    for _ in range(n):
        s = rk4(s, 0.001, u, c)
    return s
