"""A toy world for closed-loop agent tests: NOT the simulator, just its qualitative shape.

One node at the origin. A tour is a straight pass of PASS_STEPS steps (1 m, 1 s each) past the
flown waypoint, then a loiter at the waypoint until the node's data are in. The probe SNR peaks at
mid-pass and falls 2 dB per metre of waypoint error; each metre of error also lengthens the tour
by 2 m. Lower power → less energy per bit (log2(1+x) is concave) but slower delivery → loitering
→ longer tours; past d_max the node goes to full power (the failsafe) and eq. (7)'s cubic
overrun term is the cliff.
"""

from __future__ import annotations

import numpy as np
import power_policy as power

from ferry_gcs.learning.records import ProblemInfo
from ferry_gcs.learning.trial import NodeReport, Proposal, TourReport

P_MAX_W = 150.0
REQ_BITS = 20.0
PASS_STEPS = 40
MAX_STEPS = 400
TRUE_XY_M = np.array([0.0, 0.0])
ASSUMED_XY_M = np.array([1.5, -1.0])


def _snr_db(step: int, offset_m: float) -> float:
    pass_db = 10.0 - 0.75 * abs(step - PASS_STEPS / 2) if step < PASS_STEPS else 10.0
    return pass_db - 2.0 * offset_m


def fly(
    proposal: Proposal, d_max_m: float, tour_id: int, *, rng: np.random.Generator
) -> TourReport:
    """Fly one toy tour of a single-node proposal."""
    offset_m = float(np.linalg.norm(np.asarray(proposal.waypoints_m[0]) - TRUE_XY_M))
    params = proposal.power[0]
    theta = np.array([params.p_target_frac, params.rt_db])
    bits, energy_j, length_m = 0.0, 0.0, 2.0 * offset_m
    elig = np.zeros(2)
    for step in range(MAX_STEPS):
        if step >= PASS_STEPS and bits >= REQ_BITS:
            break
        length_m += 1.0
        if bits >= REQ_BITS:
            continue
        s_db = _snr_db(step, offset_m)
        if not proposal.learning_autopilot or length_m > d_max_m:
            u = 1.0  # Reference, or the failsafe: full power, no eligibility
        elif params.sigma_frac == 0.0:
            u = float(
                np.clip(
                    power.mean_power_frac(theta, np.array([s_db]), params.phi_per_db)[0], 0.0, 1.0
                )
            )
        else:
            s_arr = np.array([s_db])
            u_arr = power.sample_power_frac(
                theta, s_arr, params.sigma_frac, params.phi_per_db, rng=rng
            )
            elig += power.eligibility(theta, s_arr, u_arr, params.sigma_frac, params.phi_per_db)
            u = float(u_arr[0])
        rate = np.log2(1.0 + u * P_MAX_W * 10.0 ** (s_db / 10.0) / P_MAX_W)
        need = REQ_BITS - bits
        frac = min(1.0, need / rate) if rate > 0 else 1.0  # charge only the time actually needed
        bits += rate * frac
        energy_j += u * P_MAX_W * frac
    node = NodeReport(
        energy_j=energy_j,
        delivered_bits=bits,
        req_bits=REQ_BITS,
        eligibility=(float(elig[0]), float(elig[1])),
    )
    return TourReport(
        tour_id=tour_id,
        length_m=length_m,
        duration_s=length_m,
        nodes=(node,),
        failsafe=length_m > d_max_m,
    )


def reference_tour() -> TourReport:
    """The Reference tour flown at the assumed position (deterministic)."""
    from ferry_gcs.learning.trial import PowerParams

    ref = Proposal(
        waypoints_m=(tuple(ASSUMED_XY_M),),
        power=(PowerParams(p_target_frac=1.0, rt_db=-np.inf, sigma_frac=0.0),),
        learning_autopilot=False,
    )
    return fly(ref, np.inf, 0, rng=np.random.default_rng(0))


def problem() -> ProblemInfo:
    """The toy problem: d_max = 2 × the Reference length (docs/MODEL.md "Problems")."""
    ref = reference_tour()
    return ProblemInfo(
        node_ids=("n1",),
        tour_order=(0,),
        initial_waypoints_m=ASSUMED_XY_M.reshape(1, 2),
        d_max_m=2.0 * ref.length_m,
        reference_energy_j=ref.nodes[0].energy_j,
    )
