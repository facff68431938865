"""Radio model, eqs. (1)-(4): path loss, dipole patterns, SNR with noise and interference, rate.

Arrays broadcast over a leading lane axis L and, where a node axis appears, (L, n). The dipole
gain constant 1.5 (1.76 dBi) of the paper is left out (docs/MODEL.md): it is a constant factor
that would only rescale P0.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = [
    "DB_FLOOR_LINEAR",
    "dipole_factor",
    "link_gain",
    "path_gain",
    "probe_snr",
    "shannon_rate_bps",
    "snr_db",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

DB_FLOOR_LINEAR = 1e-30
"""Linear SNR floor before taking dB: an exact dipole null reads −300 dB, not −inf [-]."""


def path_gain(
    dist_sq_m2: FloatArray, *, path_loss_exp: FloatArray | float, d0_m: FloatArray | float = 1.0
) -> FloatArray:
    """Isotropic path gain (d0 / max(d, d0))^ε of eq. (2), from the squared distance.

    Parameters
    ----------
    dist_sq_m2 : ndarray
        Squared transmitter-receiver distance |Xa − Xb|² [m²].
    path_loss_exp : float or ndarray
        Propagation decay ε [-].
    d0_m : float or ndarray
        Reference distance d0 [m]; closer distances are clamped to it.

    Returns
    -------
    ndarray
        P(a, b) / P0 [-].
    """
    d0_sq = np.square(d0_m)
    return np.power(np.maximum(dist_sq_m2, d0_sq) / d0_sq, -0.5 * path_loss_exp)


def dipole_factor(
    axis_x: FloatArray,
    axis_y: FloatArray,
    axis_z: FloatArray,
    dx_m: FloatArray,
    dy_m: FloatArray,
    dz_m: FloatArray,
    dist_sq_m2: FloatArray,
) -> FloatArray:
    """sin²ξ of eq. (3): ξ the angle between a unit dipole axis and the direction (dx, dy, dz).

    sin²ξ = 1 − (axis·d)² / |d|²; the sign of d does not matter.
    """
    dot = axis_x * dx_m + axis_y * dy_m + axis_z * dz_m
    return 1.0 - np.square(dot) / np.maximum(dist_sq_m2, 1e-300)


def link_gain(
    aircraft_xyz_m: tuple[FloatArray, FloatArray, FloatArray],
    aircraft_axis: tuple[FloatArray, FloatArray, FloatArray],
    node_xyz_m: tuple[FloatArray, FloatArray, FloatArray],
    node_axis: tuple[FloatArray, FloatArray, FloatArray],
    *,
    path_loss_exp: FloatArray | float,
    d0_m: FloatArray | float = 1.0,
) -> FloatArray:
    """P'(a, b) / P0 of eqs. (2)-(3): both dipole factors times the path gain.

    Parameters
    ----------
    aircraft_xyz_m, aircraft_axis : tuple of 3 ndarray, shape (L, 1)
        Aircraft position [m] and unit dorsal axis.
    node_xyz_m, node_axis : tuple of 3 ndarray, shape (L, n)
        Node positions [m] and unit dipole axes.
    path_loss_exp, d0_m
        ε [-] and d0 [m], shape (L, 1) or scalar.

    Returns
    -------
    ndarray, shape (L, n)
        sin²ξ_ab·sin²ξ_ba·(d0/d)^ε [-]; the received power is this times the transmit power.
    """
    dx = node_xyz_m[0] - aircraft_xyz_m[0]
    dy = node_xyz_m[1] - aircraft_xyz_m[1]
    dz = node_xyz_m[2] - aircraft_xyz_m[2]
    dsq = dx * dx + dy * dy + dz * dz
    g_air = dipole_factor(*aircraft_axis, dx, dy, dz, dsq)
    g_node = dipole_factor(*node_axis, dx, dy, dz, dsq)
    return g_air * g_node * path_gain(dsq, path_loss_exp=path_loss_exp, d0_m=d0_m)


def probe_snr(
    gain: FloatArray,
    has_data: BoolArray,
    *,
    p_max_w: FloatArray | float,
    noise_w: FloatArray | float,
    interference_duty: FloatArray | float,
    source_noise_w: FloatArray | float = 0.0,
) -> FloatArray:
    """Linear SNR of every node's probe at P_max, eq. (1).

    Parameters
    ----------
    gain : ndarray, shape (L, n)
        Link gains P'/P0 from :func:`link_gain` [-].
    has_data : ndarray of bool, shape (L, n)
        Nodes that still hold data; each interferes with every OTHER node at duty·P_max.
    p_max_w, noise_w, interference_duty
        P_max [W], background noise N [W], interference duty [-]; scalar or (L, 1).
    source_noise_w : float or ndarray, shape (L, 1)
        Power received from the isotropic point noise sources [W].

    Returns
    -------
    ndarray, shape (L, n)
        SNR_i = P_max·g_i / (N + noise sources + Σ_{j≠i, j has data} duty·P_max·g_j) [-].
    """
    signal_w = p_max_w * gain
    talking_w = np.where(has_data, signal_w, 0.0)
    if gain.shape[-1] == 1:
        others_w = np.zeros_like(signal_w)
    else:
        others_w = np.sum(talking_w, axis=-1, keepdims=True) - talking_w
    return signal_w / (noise_w + source_noise_w + interference_duty * others_w)


def snr_db(snr: FloatArray) -> FloatArray:
    """10·log10(SNR), floored at −300 dB so a dipole null stays finite [dB]."""
    return 10.0 * np.log10(np.maximum(snr, DB_FLOOR_LINEAR))


def shannon_rate_bps(snr: FloatArray, *, bandwidth_hz: FloatArray | float = 1.0) -> FloatArray:
    """Rate β·log2(1 + SNR), eq. (4) [bit/s]."""
    return bandwidth_hz * np.log2(1.0 + snr)
