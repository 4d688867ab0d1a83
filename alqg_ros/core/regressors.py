"""
The linear regressions of the model's own equations over one period (trapezoidal rule).

Each uncertain parameter appears in exactly one equation of the model (section 1.4 of the
paper), and with every state measured (eq. 1.10) each equation is linear in its parameter once
the measured states are substituted. Over one period ``[t_k-1, t_k]`` with the command
``u_k-1`` held, the trapezoidal rule on eqs. 1.2-1.3 and 1.8 (sign of eq. 1.9) gives

``L (omega_k - omega_k-1) / dt - (tau_k + tau_k-1) / 2 = -k_f (omega_k + omega_k-1) / 2``
(2 rows, one per wheel, the shared ``k_f``), and

``(tau_k,i - tau_k-1,i) / dt - k_g u_k-1,i = -k_bw,i (tau_k,i + tau_k-1,i) / 2`` (one row per
motor, ``i`` = right, left),

i.e. ``z = phi theta_p`` with a scalar parameter ``theta_p`` per equation. The adapters
:mod:`~alqg_ros.core.rls_adapter` and :mod:`~alqg_ros.core.noise_aware_adapter` both use them.
"""

from typing import Sequence, Tuple


#: One regression ``(z, phi)`` as tuples of floats (a row per equation it stacks).
Row = Tuple[Tuple[float, ...], Tuple[float, ...]]


def trapezoid_rows(y_prev: Sequence[float], y: Sequence[float], u_prev: Sequence[float],
                   dt: float, d1: float, d2: float, k_g: float) -> Tuple[Row, Row, Row]:
    """
    Return ``(z, phi)`` of the three regressions over ``[t_k-1, t_k]`` as Python floats.

    Parameters
    ----------
    y_prev, y : sequence of float, length 4
        Measurements at ``t_k-1`` and ``t_k`` (``[omega_r, omega_l, tau_r, tau_l]``).
    u_prev : sequence of float, length 2
        Command held over the period, V.
    dt : float
        Period, s.
    d1, d2 : float
        Entries of the inertia matrix ``L`` (eqs. 1.4-1.5, 1.11).
    k_g : float
        Motor input gain (eq. 1.8).

    Returns
    -------
    tuple of (z, phi)
        For ``k_f``: 2-tuples (one row per wheel); for ``k_bw_r``, ``k_bw_l``: 1-tuples.

    """
    w0r, w0l, t0r, t0l = y_prev
    w1r, w1l, t1r, t1l = y
    ur, ul = u_prev
    dwr, dwl = (w1r - w0r) / dt, (w1l - w0l) / dt
    tmr, tml = 0.5 * (t0r + t1r), 0.5 * (t0l + t1l)
    return (((d1 * dwr + d2 * dwl - tmr, d2 * dwr + d1 * dwl - tml),
             (-0.5 * (w0r + w1r), -0.5 * (w0l + w1l))),
            (((t1r - t0r) / dt - k_g * ur,), (-tmr,)),
            (((t1l - t0l) / dt - k_g * ul,), (-tml,)))
