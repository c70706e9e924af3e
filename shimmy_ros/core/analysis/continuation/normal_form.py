"""The first Lyapunov coefficient of a Hopf point, for any plant, by finite differences.

Kuznetsov, Elements of Applied Bifurcation Theory (3rd ed., 2004), eq (3.20): with
A q = i omega q, A^T p = -i omega p, <p, q> = 1 and the multilinear forms B, C of the
right-hand side's Taylor expansion at the equilibrium,

    Re c_1 = 1/2 Re[ <p, C(q, q, conj q)> - 2 <p, B(q, A^-1 B(q, conj q))>
                     + <p, B(conj q, (2 i omega - A)^-1 B(q, q))> ],

and l_1 = Re c_1 / omega. B and C are evaluated by central differences of the plant's
right-hand side along real directions, and extended to complex arguments by linearity.
q is scaled so that the amplitude state's component is 1/2: then x = z q + conj(z q) has
that state's amplitude |z|, and near the Hopf point r' = Re(lambda) r + Re(c_1) r^3, so the
cycles have amplitude A^2 = -Re(lambda) / Re c_1 (negative Re c_1: supercritical). This is
the quantity :class:`shimmy_ros.core.analysis.limit_cycles.Hopf` estimates from two small
cycles (its ``lyapunov_coefficient``), computed independently.
"""

import numpy as np

#: Step of the second difference, in units of the direction's largest component.
H2 = 1e-4
#: Step of the third difference.
H3 = 2e-3


def _second(f, x, u, f0):
    """D^2 f(x)[u, u] (real u); f0 = f(x)."""
    scale = float(np.max(np.abs(u)))
    if scale == 0.0:
        return np.zeros_like(x)
    h = H2 / scale
    return (f(x + h * u) - 2.0 * f0 + f(x - h * u)) / (h * h)


def _third(f, x, u):
    """D^3 f(x)[u, u, u] (real u)."""
    scale = float(np.max(np.abs(u)))
    if scale == 0.0:
        return np.zeros_like(x)
    h = H3 / scale
    return (f(x + 2 * h * u) - 2.0 * f(x + h * u) + 2.0 * f(x - h * u)
            - f(x - 2 * h * u)) / (2.0 * h ** 3)


def _bilinear_real(f, x, u, w, f0):
    """B(u, w) for real u, w by polarisation."""
    return 0.25 * (_second(f, x, u + w, f0) - _second(f, x, u - w, f0))


def trilinear_qqbar(f, x, q):
    """C(q, q, conj q) by polarisation of the cubic form."""
    a, b = q.real, q.imag
    cp, cm = _third(f, x, a + b), _third(f, x, a - b)
    ca, cb = _third(f, x, a), _third(f, x, b)
    c_aab = (cp - cm - 2.0 * cb) / 6.0
    c_abb = (cp + cm - 2.0 * ca) / 6.0
    return ca + c_abb + 1j * (c_aab + cb)


def first_lyapunov(f, x, jac, omega, q, amplitude_index):
    """Re c_1 (1/(s unit^2) of the amplitude state) of the Hopf point (module docstring).

    f: x -> dx/dt at the point's speed and parameters; x: the equilibrium; jac: the
    Jacobian there; omega > 0 with jac q = i omega q. B is bilinear and symmetric, so with
    q = a + i b: B(q, conj q) = B(a, a) + B(b, b), B(q, q) = B(a, a) - B(b, b) + 2i B(a, b),
    and for the real h11 and the complex h20 = c + i d,
    B(q, h11) = B(a, h11) + i B(b, h11), B(conj q, h20) = B(a, c) + B(b, d) + i (B(a, d) -
    B(b, c)).
    """
    q = np.asarray(q, dtype=complex)
    q = q * (0.5 / q[amplitude_index])
    vals, vecs = np.linalg.eig(jac.T)
    left = vecs[:, int(np.argmin(np.abs(vals - 1j * omega)))]     # left^T jac = i w left^T
    left = left / (left @ q)                                      # <p, y> = left^T y
    n = x.size
    f0 = f(x)
    a, b = q.real, q.imag
    b_aa, b_bb = _second(f, x, a, f0), _second(f, x, b, f0)
    b_ab = _bilinear_real(f, x, a, b, f0)
    b_qqbar = b_aa + b_bb
    b_qq = b_aa - b_bb + 2j * b_ab
    h11 = np.linalg.solve(jac, b_qqbar)
    h20 = np.linalg.solve(2j * omega * np.eye(n) - jac, b_qq)
    b_q_h11 = _bilinear_real(f, x, a, h11, f0) + 1j * _bilinear_real(f, x, b, h11, f0)
    c, d = h20.real, h20.imag
    b_qbar_h20 = (_bilinear_real(f, x, a, c, f0) + _bilinear_real(f, x, b, d, f0)
                  + 1j * (_bilinear_real(f, x, a, d, f0) - _bilinear_real(f, x, b, c, f0)))
    value = left @ trilinear_qqbar(f, x, q) - 2.0 * (left @ b_q_h11) + left @ b_qbar_h20
    return 0.5 * float(value.real)
