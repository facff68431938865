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
    power_step=0.3, power_cliff_width=0.5, power_cliff_floor=0.1, transfer_cliff_width=None,
    power_sigma_frac=0.2,
    power_phi_per_db=1.0, p_target_init_frac=1.0, rt_init_db=-15.0, p_target_bounds=(0.0, 1.0),
    rt_bounds_db=(-40.0, 40.0), half_power_frac=0.5, rho=3.0, meta_sigma=0.2, meta_step=0.3,
    meta_step_rule="natural", meta_fisher_ridge=0.01, meta_step_normalised=True,
    meta_rt_scale_db=0.25, meta_gamma=0.25, meta_window=2, autodetect_tau=None,
    autodetect_tau_factor=0.21, quality_smoothing=0.9, quality_threshold=0.0,
    transfer_freeze_on_quality_drop=True, transfer_quality_init=0.1, exploit_power="mean",
    exploit_margin=None, exploit_window=21, exploit_margin_rule="raise",
    transfer_rt_init_db=None,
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
        "energy_j": "a996e73879de94627a649d0acaf3fd59b367a3b17d9de91c216a1f7cdb9e1824",
        "length_m": "0e19ad725bd87e9399c9ccad3af09a671f088815382d648700e584ea78a46413",
        "reference_energy_j": "a8db25c3e7179da935f7a5add38cb2832afa0659b9685cb4aa09e96a65065061",
        "reference_length_m": "24d683a5c1bd9771eb21cbb0cab10096ceaea2857c262c1f035a87bbd0dec1be",
        "d_max_m": "3afc1f2d67993ffd0faa4b48902afae8e405edd770c4e50f94b897c3b0f135cf",
        "quality": "ce89e7bcf57247e4822a5cd242c7041c6ae49707b53faf829406e5271d54619e",
        "theta_meta": "c9f531ea0923ea9e983469081009730ac2ed533a4ee9a5688ac9bc4d073815a8",
        "shannon_efficiency": "070bafab6d9c8b4f070a7c8ef22e0ff6d505aa321476295fa4727a630a621523",
        "per_bit_bound_j": "9ca9902439cf05e08f5b8e5f5cc223202f98d5505ce26d2c79c098fe5d412864",
        "flight_time_bound_j": "7cb82ebdc7723dd40bdadefe95d5e555a7f1f8788809c53814e39a4026b0bd80",
        "oracle_reference_j": "555468049af75e8e824be236aef2efe77eafe0efcccc9db365553f1e825c6c09",
        "best_policy_j": "eceb6d25eb844c04f7a7b695db2b363907845c90e13b10aa259f14cd0f914417",
        "best_policy_length_m": "aa809d2e5db43f2f450ade878340c850cb3930446cf7ff1c18ef6a3211e93b7f",
        "exploit_energy_j": "ae8878e47e96637cd1853ae014838cb8c8e7586fe0629955ac34f29aa9fd61e7",
        "exploit_length_m": "7eacd2236528dc0861502d696d9f50f3ce3c89dced6d20dd55a33cfad33e680a",
        "samples": "756c20d10c5338548ae69357de1f80c66cdc5d0e2f2b430887dcdaa1e477a528",
        "sum energy_j": "0x1.2531d194c1c3fp+21",
        "sum length_m": "0x1.5eb0800000000p+15",
        "sum theta_meta": "-0x1.9530ba25534dep+3",
    },
    "transfer": {
        "energy_j": "7344f9af00daa2829a557c9b02047b564d46a2fe02854e73a464c131d690fb53",
        "length_m": "cc709d8b91e0fdf5bae24a045c40e4ce72cb125ed0602d2e1150d454d7e2de4b",
        "reference_energy_j": "ab177f2742094ef48f289c1da3af2bf085b4f61a3c3912a5a99ae7e366d91dd6",
        "reference_length_m": "69b11c72a9a2e21fdbc8351ec81a4a6e06b6f2fa5364a10e0c8012852dee8e0a",
        "d_max_m": "1cda98f9725e64f00b1bee483282f636fff1b710925631357bf83d186d1c1f5a",
        "quality": "ce83c15d2069ed5b2215deacfa7d15395e7bc5473cb51e6e66472b66564b676f",
        "theta_meta": "e19c3999429e446d7e3fa122b04bbc903f7d5d656d002b817727deaa44f952a5",
        "shannon_efficiency": "b681eb512253f389ec6cf68e8194355e126795bec7260bd19ebf6b1b35d69421",
        "per_bit_bound_j": "5aa2cfa39778207467c7a3e631007b2f923f07875716f5dcb90e4d84ba9b6bd9",
        "flight_time_bound_j": "55ad7195d1de4b4a996c622369795cea15a574088de40e3f479850d36f31f3ca",
        "oracle_reference_j": "96852c193ef551567f9534f0f49efede0bad5bc2cd169e0268abe2db2c30ac0d",
        "best_policy_j": "54c0d0fab15fcc91ac0976bd401c8843ad99e735e0836c4be32a0764428a0c44",
        "best_policy_length_m": "04a779cee58b3c79d50bcf2bc7b0000c7cc2ed10da728c43e85008601ea4dbff",
        "exploit_energy_j": "d172a4f2fe2ecf62db00d7b084567bd1ef0d845e8a8fe40fe578971cafb8b154",
        "exploit_length_m": "c8fc3f3406e4a5350f9cebbf4c24e5225c06a1705d8f34e67a60e7cb27aefea3",
        "samples": "c8e9b61eeae13b2d0245f1d69974b2b14b4da1d7775c56b1fd688c942ea34ecc",
        "sum energy_j": "0x1.46395c57b0659p+21",
        "sum length_m": "0x1.de21000000000p+14",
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
