"""The connector joint fit of a user's FFRF structure (``exudyn_model.from_map.connector_joints``) where the set
lacks a DOF at both grids of an element.

A CBUSH-like element between two grids 0.03 m apart along a tilted axis n: axial and lateral springs at the
midpoint, no rotational springs, so it carries no stiffness about n. A CD frame whose z is n makes MYSTRAN's
AUTOSPC remove each grid's rotation about n, so the set's coupling block K_ij is 5 × 5 at each grid. Reference:
the element's own 6 × 6 matrix at x_j, built here from its springs by the rigid offsets (independent of the fit).
Written in basic axes, n is a combination of the three basic rotations: a fit that leaves the missing direction
to a least-squares minimum norm puts stiffness about n into the joint, which the FFRF bodies' rigid turns then
strain (4.4 % in the actuator statics of the free spacecraft sample deck in CP/CD frames).
"""

from __future__ import annotations

import numpy as np

from activemirror.exudyn_model.bodies import skew
from activemirror.exudyn_model.from_map import _joint_fit


def _rotation(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _element_at_j(n, x_i, x_j, k_axial, k_lateral):
    """6 × 6 stiffness at x_j of springs at the midpoint (translations only), δ = u_j − Γ u_i at x_j."""
    k_s = k_lateral * (np.eye(3) - np.outer(n, n)) + k_axial * np.outer(n, n)
    mid = 0.5 * (x_i + x_j)
    to_mid = np.hstack([np.eye(3), -skew(mid - x_j)])   # translation at the midpoint of a motion at x_j
    return to_mid.T @ k_s @ to_mid


def test_a_direction_both_grids_lack_carries_no_stiffness_in_the_joint():
    t = _rotation(np.radians(190.0))                   # CD axes: columns u, v and n = (0, 0.17, -0.98)
    n = t[:, 2]
    x_j = np.array([0.1, -0.2, -0.33])
    x_i = x_j + 0.03 * n
    k_true = _element_at_j(n, x_i, x_j, 2.0e4, 5.0e6)
    gamma = np.eye(6)
    gamma[:3, 3:] = -skew(x_j - x_i)
    cd = np.zeros((6, 6))
    cd[:3, :3] = cd[3:, 3:] = t                       # basic motion per CD DOF of either grid
    present = np.array([True] * 5 + [False])          # rotation about n removed at both grids
    ei, ej = gamma @ cd[:, present], cd[:, present]
    kij = -ei.T @ k_true @ ej                          # the set's coupling block, in the CD frames
    absent = np.hstack([gamma @ cd[:, ~present], cd[:, ~present]])
    fit = _joint_fit(kij, ei, ej, absent)
    np.testing.assert_allclose(-ei.T @ fit @ ej, kij, atol=1e-9 * np.abs(kij).max())   # the data met
    about_n = np.r_[np.zeros(3), n]
    assert np.abs(fit @ about_n).max() < 1e-9 * np.abs(k_true).max()                   # nothing about n
    np.testing.assert_allclose(fit, k_true, atol=1e-9 * np.abs(k_true).max())          # the element itself


def test_a_held_direction_with_stiffness_keeps_the_full_fit():
    """A grid pinned by a support (translation 1 held) where the element has stiffness along it: the coupling
    the other grid shows is kept (the fit over every symmetric K_J)."""
    x_i, x_j = np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.5])
    n = np.array([0.0, 0.0, 1.0])
    k_true = _element_at_j(n, x_i, x_j, 3.0e5, 1.0e5)
    gamma = np.eye(6)
    gamma[:3, 3:] = -skew(x_j - x_i)
    pi = np.array([False, True, True, True, True, True])
    ei, ej = gamma @ np.eye(6)[:, pi], np.eye(6)
    kij = -ei.T @ k_true @ ej
    fit = _joint_fit(kij, ei, ej, gamma @ np.eye(6)[:, ~pi])
    np.testing.assert_allclose(-ei.T @ fit @ ej, kij, atol=1e-9 * np.abs(kij).max())
