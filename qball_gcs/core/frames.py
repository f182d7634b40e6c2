"""Conversions between the paper's frame and MAVLink's NED / FRD conventions.

The core (planner, model, estimator) works in the paper's frame: world x forward (north), y left,
z up; body x forward, y left, z up; rotations right-handed about those axes, so pitch theta is
positive nose down and roll phi positive right side down, which is what makes the paper's
x'' = g theta and y'' = -g phi hold.
MAVLink uses world NED and body FRD (pitch positive nose up, yaw positive clockwise from above).

With north = x, east = -y, down = -z the two agree when
    roll_ned = phi,  pitch_ned = -theta,  yaw_ned = -psi,
    p_frd = p,  q_frd = -q,  r_frd = -r  (body rates),
so that north'' = -g pitch_ned and east'' = g roll_ned near hover, as for any multicopter.
All functions are pure and work on floats or numpy arrays of any shape.
"""

from __future__ import annotations


def ned_from_paper(x_m, y_m, z_m):
    """World position (or velocity, acceleration) paper -> NED: (north, east, down)."""
    return x_m, -y_m, -z_m


def paper_from_ned(north_m, east_m, down_m):
    """World position (or velocity, acceleration) NED -> paper: (x, y, z)."""
    return north_m, -east_m, -down_m


def euler_ned_from_paper(phi_rad, theta_rad, psi_rad):
    """Euler angles paper (phi, theta, psi) -> MAVLink (roll, pitch, yaw)."""
    return phi_rad, -theta_rad, -psi_rad


def euler_paper_from_ned(roll_rad, pitch_rad, yaw_rad):
    """Euler angles MAVLink (roll, pitch, yaw) -> paper (phi, theta, psi)."""
    return roll_rad, -pitch_rad, -yaw_rad


def rates_frd_from_paper(p_rad_s, q_rad_s, r_rad_s):
    """Body rates paper (p, q, r) -> FRD (rollspeed, pitchspeed, yawspeed)."""
    return p_rad_s, -q_rad_s, -r_rad_s


def rates_paper_from_frd(roll_rad_s, pitch_rad_s, yaw_rad_s):
    """Body rates FRD -> paper (p, q, r)."""
    return roll_rad_s, -pitch_rad_s, -yaw_rad_s
