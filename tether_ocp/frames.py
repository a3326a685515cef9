"""Rotations used by the model, on CasADi expressions: segment frames, 3-2-1 Euler angles, wind axes.

In: angles (CasADi SX/MX scalars). Out: 3x3 direction-cosine matrices or unit vectors (CasADi).

Conventions (fixed so that results compare across tools)
-------------------------------------------------------
* Local-vertical frame of the main satellite P: x along the flight direction, y along the orbit
  normal, z radially outward; it rotates with the orbit rate n about y.
* Segment j points from m_{j+1} to m_j along
  ``e3 = (-cos(phi) sin(theta), -sin(phi), -cos(phi) cos(theta))``; its frame has
  ``e1 = (de3/dtheta) / cos(phi) = (-cos(theta), 0, sin(theta))`` and
  ``e2 = -de3/dphi = (-sin(phi) sin(theta), cos(phi), -sin(phi) cos(theta))``, right-handed.
* Body attitude: 3-2-1 Euler angles (Psi, Theta, Phi) relative to the local-vertical frame;
  ``C_bl = R1(Phi) R2(Theta) R3(Psi)`` maps local-vertical components to body components.
* Wind axes: x_w along the velocity relative to the air, alpha = atan2(w, u), beta = asin(v / V).
"""

from __future__ import annotations

import casadi as ca

__all__ = ["segment_frame", "dcm_body_from_lv", "euler_rates_matrix", "wind_axes_in_body"]


def segment_frame(phi, theta):
    """Unit vectors (e1, e2, e3) of a tether segment in local-vertical components (3x1 each).

    Parameters
    ----------
    phi, theta : casadi expression
        Out-of-plane and in-plane segment angles (rad).
    """
    cp, sp, ct, st = ca.cos(phi), ca.sin(phi), ca.cos(theta), ca.sin(theta)
    e1 = ca.vertcat(-ct, 0, st)
    e2 = ca.vertcat(-sp * st, cp, -sp * ct)
    e3 = ca.vertcat(-cp * st, -sp, -cp * ct)
    return e1, e2, e3


def dcm_body_from_lv(Phi, Theta, Psi):
    """Direction-cosine matrix C_bl (body components = C_bl @ local-vertical components), 3-2-1 sequence.

    Parameters
    ----------
    Phi, Theta, Psi : casadi expression
        Roll, pitch and yaw Euler angles relative to the local-vertical frame (rad).
    """
    cf, sf = ca.cos(Phi), ca.sin(Phi)
    ct, st = ca.cos(Theta), ca.sin(Theta)
    cs, ss = ca.cos(Psi), ca.sin(Psi)
    return ca.vertcat(
        ca.horzcat(ct * cs, ct * ss, -st),
        ca.horzcat(sf * st * cs - cf * ss, sf * st * ss + cf * cs, sf * ct),
        ca.horzcat(cf * st * cs + sf * ss, cf * st * ss - sf * cs, cf * ct),
    )


def euler_rates_matrix(Phi, Theta):
    """Matrix of Eq. 7: (Phi_dot, Theta_dot, Psi_dot) = M @ (p, q, r).

    Parameters
    ----------
    Phi, Theta : casadi expression
        Roll and pitch Euler angles (rad).
    """
    cf, sf, ct, tt = ca.cos(Phi), ca.sin(Phi), ca.cos(Theta), ca.tan(Theta)
    return ca.vertcat(
        ca.horzcat(1, tt * sf, tt * cf),
        ca.horzcat(0, cf, -sf),
        ca.horzcat(0, sf / ct, cf / ct),
    )


def wind_axes_in_body(alpha, beta):
    """Unit vectors (i_w, j_w, k_w) of the wind frame in body components.

    Parameters
    ----------
    alpha, beta : casadi expression
        Angle of attack and sideslip (rad).
    """
    ca_, sa, cb, sb = ca.cos(alpha), ca.sin(alpha), ca.cos(beta), ca.sin(beta)
    i_w = ca.vertcat(ca_ * cb, sb, sa * cb)
    j_w = ca.vertcat(-ca_ * sb, cb, -sa * sb)
    k_w = ca.vertcat(-sa, 0, ca_)
    return i_w, j_w, k_w
