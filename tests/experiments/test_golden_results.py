"""The lab's numbers to the last bit: small jobs against values recorded before speed work.

Speed changes to the lab's hot path (the agent's propose/observe, the job's lane packing, the
tour kernel's arguments) must not change a single result for the same seed. These jobs cover
every single-node algorithm (cma-es and two ALGO/VARIANT lanes included) and the five-node
transfer protocol; every record array (per-trial energy and length, Θ and quality per run, the
exploit tours, the Shannon efficiency, the best-policy search, the kept trajectories) is
hashed exactly (float64 bytes), and a few sums are compared exactly too, so a failure shows
how far the numbers moved.

The learner settings are pinned here (the values of ``LearnerConfig()`` when the goldens were
recorded), so changing a default elsewhere does not touch these jobs. A change that is MEANT to
change the science (the model, a learner's rule) regenerates the goldens:
``.venv/bin/python tests/experiments/test_golden_results.py`` prints them; say why in the
commit. The values are for the compiled kernel (numba) on x86-64 with numpy 2.4; the numpy
path agrees with it to ~1e-12 only (tests/unit/sitl_sim/core/test_core_compiled.py).
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest

from ferry_gcs.experiments.job import JobSpec, run_job
from ferry_gcs.experiments.protocols import protocol
from ferry_gcs.experiments.results import ExperimentRecord
from ferry_gcs.learning import LearnerConfig
from sitl_sim.core.batch import compiled_available

PINNED = LearnerConfig(
    trials_per_epoch=4, waypoint_step_m=0.5, waypoint_step_decay=1.0, waypoint_sigma_m=1.0,
    power_step=0.3, power_cliff_width=0.5, power_cliff_floor=0.1, power_sigma_frac=0.2,
    power_phi_per_db=1.0, p_target_init_frac=1.0, rt_init_db=-30.0, p_target_bounds=(0.0, 1.0),
    rt_bounds_db=(-40.0, 40.0), half_power_frac=0.5, rho=3.0, meta_sigma=0.2, meta_step=0.3,
    meta_step_rule="natural", meta_fisher_ridge=0.01, meta_step_normalised=True,
    meta_rt_scale_db=1.0, meta_gamma=0.25, meta_window=2, autodetect_tau=None,
    autodetect_tau_factor=0.21, quality_smoothing=0.9, quality_threshold=0.0,
    transfer_freeze_on_quality_drop=True, transfer_quality_init=0.1, exploit_power="mean",
    exploit_margin=None, exploit_window=21,
)  # fmt: skip

ARRAYS = tuple(
    f.name for f in dataclasses.fields(ExperimentRecord) if f.name not in ("index", "samples")
)
"""Every per-experiment array of a record (a field added later is hashed once the goldens are
regenerated; until then the test compares the goldens it has)."""

JOBS = {
    "single-node": dict(
        algorithms=(
            "reference", "half-power", "pgrl", "pgrl-mu", "pgrl-mu/paper", "autodetect",
            "autodetect/plain", "cma-es",
        ),
        seed=2026, n_experiments=3, experiments=(0, 2), n_runs=3, n_trials=13,
    ),
    "transfer": dict(
        algorithms=("reference", "half-power", "pgrl", "transfer"),
        seed=7, n_experiments=1, experiments=(0,), n_runs=2, n_trials=10,
    ),
}  # fmt: skip
"""Experiments (0, 2) of three: a job's numbers must not depend on its neighbours either."""

GOLDEN: dict[str, dict[str, str]] = {
    "single-node": {
        "energy_j": "064a6e22ec67d628fab0cc625cb1e1226e3faee26ffe27010c5bcd2776cf1fb6",
        "length_m": "b8f97b2aacce6ce4a07090a42b2e16d2529bddf984842efb4a12fe40b476bb08",
        "reference_energy_j": "a8db25c3e7179da935f7a5add38cb2832afa0659b9685cb4aa09e96a65065061",
        "reference_length_m": "24d683a5c1bd9771eb21cbb0cab10096ceaea2857c262c1f035a87bbd0dec1be",
        "d_max_m": "3afc1f2d67993ffd0faa4b48902afae8e405edd770c4e50f94b897c3b0f135cf",
        "quality": "8fd374ae2eff6e3d0d68e4fa0500fcc6af42b2039cba1cc719a32e890be6a68d",
        "theta_meta": "46d32d61a1f9d51c17fbc42179aaa5a7b1ca7d51f53988a716228613c5470bcc",
        "shannon_efficiency": "9da8b90dd4c698e41319176f89a985f3b34085e9e5bd08c2d9f965e5bd2cdbc2",
        "per_bit_bound_j": "9ca9902439cf05e08f5b8e5f5cc223202f98d5505ce26d2c79c098fe5d412864",
        "flight_time_bound_j": "7cb82ebdc7723dd40bdadefe95d5e555a7f1f8788809c53814e39a4026b0bd80",
        "oracle_reference_j": "555468049af75e8e824be236aef2efe77eafe0efcccc9db365553f1e825c6c09",
        "best_policy_j": "eceb6d25eb844c04f7a7b695db2b363907845c90e13b10aa259f14cd0f914417",
        "best_policy_length_m": "aa809d2e5db43f2f450ade878340c850cb3930446cf7ff1c18ef6a3211e93b7f",
        "exploit_energy_j": "2ba06dd0f7ec5dea53d07c8d8017c2e6b84e479a8e3aa8e110809018d42b585d",
        "exploit_length_m": "20dc6e5b435adc77418efe3de3105a7be8e7cc3e6b85b017ad93921bbb7e4e0f",
        "samples": "2d332b69640d18b6aa8ddc59447d1b999fca07c41e3107e09ba807b65e5f3f61",
        "sum energy_j": "0x1.2b42c1de3446ap+21",
        "sum length_m": "0x1.5a2d000000000p+15",
        "sum theta_meta": "-0x1.9141c1f59cad2p+3",
    },
    "transfer": {
        "energy_j": "9e63529ee2fe2214f4f145fc2b56870bd3c9c1347851b69504fc1918b682687b",
        "length_m": "197d60eaada76f0a87ad4004e7ff9ffaf7e44aa767818a853876f7049ac1c4c2",
        "reference_energy_j": "ab177f2742094ef48f289c1da3af2bf085b4f61a3c3912a5a99ae7e366d91dd6",
        "reference_length_m": "69b11c72a9a2e21fdbc8351ec81a4a6e06b6f2fa5364a10e0c8012852dee8e0a",
        "d_max_m": "1cda98f9725e64f00b1bee483282f636fff1b710925631357bf83d186d1c1f5a",
        "quality": "ce83c15d2069ed5b2215deacfa7d15395e7bc5473cb51e6e66472b66564b676f",
        "theta_meta": "e19c3999429e446d7e3fa122b04bbc903f7d5d656d002b817727deaa44f952a5",
        "shannon_efficiency": "69367d5cfffe97646bb76794a239a9b854e8237f6d2c4e0f44876f426d7c1848",
        "per_bit_bound_j": "5aa2cfa39778207467c7a3e631007b2f923f07875716f5dcb90e4d84ba9b6bd9",
        "flight_time_bound_j": "55ad7195d1de4b4a996c622369795cea15a574088de40e3f479850d36f31f3ca",
        "oracle_reference_j": "96852c193ef551567f9534f0f49efede0bad5bc2cd169e0268abe2db2c30ac0d",
        "best_policy_j": "54c0d0fab15fcc91ac0976bd401c8843ad99e735e0836c4be32a0764428a0c44",
        "best_policy_length_m": "04a779cee58b3c79d50bcf2bc7b0000c7cc2ed10da728c43e85008601ea4dbff",
        "exploit_energy_j": "f87ecfc8d3ef865f11c6b0227729f5db40548f6b15955b12ed36512f51460bad",
        "exploit_length_m": "d44956d60cb91fd66155a6601eac3f7dec77c656098557d52d47f130a865779b",
        "samples": "abadc1d0954a9cb1f98e6c8b7e80b14e573e0441dc9f3f5c129e8f327dced1d2",
        "sum energy_j": "0x1.579c43f2e7929p+21",
        "sum length_m": "0x1.e015000000000p+14",
        "sum theta_meta": "0x1.147ae147ae148p-1",
    },
}
"""Per job: the sha256 of every record array and the hex of a few sums (see the docstring)."""


def _spec(name: str) -> JobSpec:
    job = dict(JOBS[name])
    algorithms = job.pop("algorithms")
    spec = dataclasses.replace(protocol(name), algorithms=algorithms, config=PINNED)
    return JobSpec(protocol=spec, search_runs=1, **job)  # type: ignore[arg-type]


def digest(records: list[ExperimentRecord]) -> dict[str, str]:
    """sha256 per record array (float64 bytes, experiments in order), and exact sums."""
    out: dict[str, str] = {}
    for name in ARRAYS:
        h = hashlib.sha256()
        for rec in records:
            h.update(np.ascontiguousarray(getattr(rec, name), dtype=np.float64).tobytes())
        out[name] = h.hexdigest()
    h = hashlib.sha256()
    for rec in records:
        for s in rec.samples:
            h.update(s.algorithm.encode())
            for a in (s.x_m, s.y_m, s.power_w, s.waypoints_m):
                h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    out["samples"] = h.hexdigest()
    out["sum energy_j"] = float(sum(r.energy_j.sum() for r in records)).hex()
    out["sum length_m"] = float(sum(r.length_m.sum() for r in records)).hex()
    out["sum theta_meta"] = float(sum(r.theta_meta.sum() for r in records)).hex()
    return out


@pytest.mark.skipif(not compiled_available(), reason="goldens are the compiled kernel's")
@pytest.mark.parametrize("name", sorted(JOBS))
def test_lab_numbers_are_bit_identical_to_the_goldens(name: str) -> None:
    want = GOLDEN[name]
    got = {k: v for k, v in digest(run_job(_spec(name))).items() if k in want}
    moved = {
        k: (float.fromhex(want[k]), float.fromhex(got[k])) for k in want if k.startswith("sum")
    }
    assert got == want, f"{name}: the lab's numbers changed; sums (golden, now): {moved}"


if __name__ == "__main__":
    for job_name in sorted(JOBS):
        print(f"    {job_name!r}: {{")
        for key, value in digest(run_job(_spec(job_name))).items():
            print(f"        {key!r}: {value!r},")
        print("    },")
