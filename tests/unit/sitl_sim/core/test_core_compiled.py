"""The compiled fly_tours kernel (compiled.py) against the numpy path, option by option.

Both paths run the same model in the same operation order; they differ only in the last bits of
the transcendentals (numpy's SIMD loops vs libm), so floats must agree to 1e-9 relative and every
integer, flag and the path length (sums of v·Δt, no transcendental) exactly.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from core_problems import five_node, mixed_worlds, plan, single_node

from sitl_sim.core import (
    AircraftSpec,
    FieldLanes,
    NodeTruth,
    NoiseSource,
    RadioSpec,
    ServiceMode,
    TourBatch,
    TourLanes,
    TourPlan,
    World,
    fly_tours,
)
from sitl_sim.core import batch as batch_module

# The compiled path is expected wherever numba is installed, and always in CI: there a missing or
# broken numba fails this module (the import below) instead of skipping the parity tests.
if importlib.util.find_spec("numba") is None and os.environ.get("CI") != "true":
    pytest.skip(
        "numba is not installed (the `fast` extra): no compiled path to check",
        allow_module_level=True,
    )
import numba  # noqa: F401

EXACT = ("steps", "duration_s", "length_m", "failsafe", "aborted", "reached_end")
CLOSE = ("energy_j", "delivered_bits", "eligibility")
TRAJ_CLOSE = ("x_m", "y_m", "heading_rad", "roll_rad", "power_w", "probe_snr_db")


KERNEL_KNOWS = {
    RadioSpec: {
        "path_loss_exp",
        "p_max_w",
        "noise_w",
        "bandwidth_hz",
        "d0_m",
        "interference_duty",
        "truncated_eligibility",
        "sigmoid_noise",
    },
    AircraftSpec: {
        "speed_mps",
        "max_turn_rate_dps",
        "altitude_m",
        "dt_s",
        "loiter_clockwise",
        "acceptance_radius_m",
    },
    NodeTruth: {"id", "position_m", "dipole", "req_bits"},
    NoiseSource: {"position_m", "power_w"},
    World: {"name", "radio", "aircraft", "nodes", "noise_sources", "start_m", "end_m"},
    TourPlan: {
        "waypoints_m",
        "served_node",
        "mode",
        "p_target_frac",
        "rt_db",
        "sigma_frac",
        "phi_per_db",
        "d_max_m",
        "d_hardmax_m",
    },
    FieldLanes: {
        "node_x_m",
        "node_y_m",
        "node_z_m",
        "dipole_x",
        "dipole_y",
        "dipole_z",
        "req_bits",
        "path_loss_exp",
        "d0_m",
        "p_max_w",
        "noise_w",
        "duty",
        "bandwidth_hz",
        "source_xyz_m",
        "source_p_w",
        "p_target_frac",
        "rt_db",
        "sigma_frac",
        "phi_per_db",
        "learning",
        "d_max_m",
        "dt_s",
        "any_random",
        "truncated_score",
        "sigmoid_noise",
        "node_ids",
    },
    TourLanes: {
        "field",
        "wp_x_m",
        "wp_y_m",
        "wp_node",
        "n_legs",
        "end_x_m",
        "end_y_m",
        "speed_mps",
        "omega_rps",
        "radius_m",
        "direction",
        "acceptance_m",
        "arrival_m",
        "altitude_m",
        "d_hardmax_m",
        "dt_s",
    },
}
"""Every spec, plan and packed-lane field the kernel was written against (and is tested for)."""


def test_the_kernel_knows_every_model_option() -> None:
    # A new option in a spec, a plan or the packed lanes is silently ignored by compiled.py
    # until it is ported there: this fails first, naming it. Port it, cover it below, list it.
    for cls, known in KERNEL_KNOWS.items():
        fields = {f.name for f in dataclasses.fields(cls)}
        assert fields == known, (
            f"{cls.__name__}: new {sorted(fields - known)}, gone {sorted(known - fields)}"
        )


def _fly(
    worlds,
    plans,
    seeds,
    *,
    jit: bool,
    monkeypatch: pytest.MonkeyPatch | None = None,
    bit_generator=np.random.PCG64,
    **kw,
) -> TourBatch:
    rngs = [np.random.Generator(bit_generator(s)) for s in seeds]
    return fly_tours(worlds, plans, rngs, jit=jit, **kw)


def _compare(worlds, plans, monkeypatch, *, seeds=None, **kw) -> TourBatch:
    """Fly both paths; assert they agree; return the compiled batch."""
    seeds = range(len(worlds)) if seeds is None else seeds
    ref = _fly(worlds, plans, seeds, jit=False, monkeypatch=monkeypatch, **kw)
    out = _fly(worlds, plans, seeds, jit=True, monkeypatch=monkeypatch, **kw)
    assert batch_module.compiled_available()
    for name in EXACT:
        np.testing.assert_array_equal(getattr(out, name), getattr(ref, name), err_msg=name)
        assert getattr(out, name).dtype == getattr(ref, name).dtype, name
    for name in CLOSE:
        np.testing.assert_allclose(
            getattr(out, name), getattr(ref, name), rtol=1e-9, atol=1e-9, err_msg=name
        )
    assert (out.trajectories is None) == (ref.trajectories is None)
    for a, b in zip(out.trajectories or (), ref.trajectories or (), strict=True):
        np.testing.assert_array_equal(a.time_s, b.time_s)
        np.testing.assert_array_equal(a.served_node, b.served_node)
        assert a.served_node.dtype == b.served_node.dtype
        for name in TRAJ_CLOSE:
            np.testing.assert_allclose(
                getattr(a, name), getattr(b, name), rtol=1e-9, atol=1e-9, err_msg=name
            )
    return out


@pytest.mark.parametrize("kind", ["reference", "half", "learning", "learning-lo"])
def test_single_node_every_mode(kind: str, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(2024)
    worlds = [single_node(rng) for _ in range(24)]
    plans = [
        plan(w, kind, waypoints_m=np.array([w.nodes[0].position_m]) + rng.normal(size=(1, 2)))
        for w in worlds
    ]
    out = _compare(worlds, plans, monkeypatch, seeds=range(100, 124), record=kind == "learning")
    assert out.reached_end.all() and np.all(out.energy_j > 0.0)
    # Draws only where σ > 0: the learning modes report eligibility, the others none.
    assert np.any(out.eligibility != 0.0) == kind.startswith("learning")


@pytest.mark.parametrize("kind", ["reference", "half", "learning"])
def test_five_node_every_mode(kind: str, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(77)
    worlds = [five_node(rng) for _ in range(6)]
    out = _compare(worlds, [plan(w, kind) for w in worlds], monkeypatch, record=True)
    served = np.concatenate([t.served_node for t in out.trajectories])
    assert set(served.tolist()) == {-1, 0, 1, 2, 3, 4}


def test_failsafe_and_hardmax(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(5)
    worlds = [single_node(rng, req_bits=60.0) for _ in range(12)]
    plans = [
        plan(
            w, "learning-lo", d_max_m=[70.0, 90.0, 200.0][i % 3], d_hardmax_m=[110.0, np.inf][i % 2]
        )
        for i, w in enumerate(worlds)
    ]
    out = _compare(worlds, plans, monkeypatch, record=True)
    assert 0 < out.failsafe.sum() < 12 and 0 < out.aborted.sum() < 12


@pytest.mark.parametrize("parity", [0, 1])
def test_mixed_worlds_in_one_batch(parity: int, monkeypatch: pytest.MonkeyPatch) -> None:
    # Per-lane ε, duty, 0-2 noise sources (zero-padded), loiter direction, speed, turn rate and
    # both eligibility forms in one batch; single- and five-node as separate batches (node count).
    worlds = mixed_worlds(np.random.default_rng(31))
    ws = worlds[parity::2]
    kinds = ["reference", "learning", "half", "learning-lo"]
    ps = [plan(w, kinds[k % 4]) for k, w in enumerate(ws)]
    _compare(ws, ps, monkeypatch, record=True)


@pytest.mark.parametrize("sigmoid_noise", [False, True])
@pytest.mark.parametrize("truncated", [False, True])
def test_eligibility_forms(
    truncated: bool, sigmoid_noise: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    # RadioSpec.truncated_eligibility both ways, with draws pressed against both bounds (P_target
    # near 0 and 1) where the truncation normaliser's derivative is largest; and the std scaled
    # by the sigmoid (RadioSpec.sigmoid_noise) or not.
    rng = np.random.default_rng(8)
    worlds = [
        dataclasses.replace(
            w, radio=RadioSpec(truncated_eligibility=truncated, sigmoid_noise=sigmoid_noise)
        )
        for w in (single_node(rng) for _ in range(8))
    ]
    plans = [
        dataclasses.replace(
            plan(w, "learning"), p_target_frac=np.array([p]), sigma_frac=np.array([s])
        )
        for w, p, s in zip(
            worlds, [0.02, 0.5, 0.98, 1.0] * 2, [0.05, 0.2, 0.5, 1.0] * 2, strict=True
        )
    ]
    out = _compare(worlds, plans, monkeypatch)
    assert np.all(out.eligibility != 0.0)


def test_radio_and_aircraft_options(monkeypatch: pytest.MonkeyPatch) -> None:
    # Every remaining RadioSpec / AircraftSpec / World field off its default, one lane each way.
    rng = np.random.default_rng(12)
    radios = [
        RadioSpec(p_max_w=80.0),
        RadioSpec(noise_w=0.5),
        RadioSpec(bandwidth_hz=2.0),
        RadioSpec(d0_m=4.0),
        RadioSpec(d0_m=0.5, path_loss_exp=2.2),
    ]
    aircraft = [
        AircraftSpec(altitude_m=1.0),
        AircraftSpec(acceptance_radius_m=3.0),
        AircraftSpec(altitude_m=6.0, acceptance_radius_m=0.5),
        AircraftSpec(),
        AircraftSpec(loiter_clockwise=False, max_turn_rate_dps=30.0),
    ]
    worlds = [
        dataclasses.replace(
            five_node(rng),
            radio=r,
            aircraft=a,
            start_m=(float(rng.uniform(-5, 5)), 45.0),
            end_m=(45.0, -3.0),
        )
        for r, a in zip(radios, aircraft, strict=True)
    ]
    plans = [
        plan(w, kind)
        for w, kind in zip(
            worlds, ["learning", "half", "learning-lo", "reference", "learning"], strict=True
        )
    ]
    # A cap in case a variant never reaches c (both paths would agree on that too).
    _compare(worlds, plans, monkeypatch, record=True, max_steps=20_000)


def test_other_time_step(monkeypatch: pytest.MonkeyPatch) -> None:
    # Δt is per batch; 0.1 s changes the block boundaries per metre and the loiter polygon.
    rng = np.random.default_rng(13)
    worlds = [
        dataclasses.replace(single_node(rng), aircraft=AircraftSpec(dt_s=0.1)) for _ in range(6)
    ]
    out = _compare(worlds, [plan(w, "learning") for w in worlds], monkeypatch)
    assert np.all(out.steps > 128)  # several uniform blocks per lane


def test_plan_options(monkeypatch: pytest.MonkeyPatch) -> None:
    # φ = 0 (sigmoid 1/2), finite R_T, σ on some nodes only, P_target 0 on one node, repeated and
    # permuted loiters, fewer loiters than nodes, none at all (padding mixes m = 0..6).
    rng = np.random.default_rng(14)
    worlds = [five_node(rng) for _ in range(6)]
    pos = [np.array([nd.position_m for nd in w.nodes]) for w in worlds]
    loiters = [
        np.array([2, 0, 4, 1, 3]),
        np.array([1, 3]),
        np.array([], dtype=np.intp),
        np.array([0, 0, 2, 4, 1, 3]),
        np.array([4]),
        np.array([3, 1, 0, 2, 4]),
    ]
    plans = []
    for _w, p, nodes, k in zip(worlds, pos, loiters, range(6), strict=True):
        mode = ServiceMode.LEARNING if k % 3 else ServiceMode.REFERENCE
        plans.append(
            TourPlan(
                waypoints_m=p[nodes].reshape(-1, 2) + rng.normal(size=(len(nodes), 2)),
                served_node=nodes,
                mode=mode,
                p_target_frac=np.array([1.0, 0.6, 0.3, 0.9, 0.0 if k == 4 else 0.5]),
                rt_db=np.array([-np.inf, 0.0, 10.0, -5.0, 3.0]),
                sigma_frac=np.array([0.0, 0.2, 0.0, 0.1, 0.3]),
                phi_per_db=np.array([0.0, 1.0, 0.5, 2.0, 0.0]),
                d_max_m=250.0,
                d_hardmax_m=400.0,
            )
        )
    _compare(worlds, plans, monkeypatch, record=True)


def test_step_cap_aborts_both_ways(monkeypatch: pytest.MonkeyPatch) -> None:
    # P_target 0 never completes: the lane loiters until the cap, which marks it aborted.
    rng = np.random.default_rng(15)
    worlds = [single_node(rng) for _ in range(4)]
    plans = [
        dataclasses.replace(plan(w, "half"), p_target_frac=np.array([0.0 if i < 2 else 0.5]))
        for i, w in enumerate(worlds)
    ]
    out = _compare(worlds, plans, monkeypatch, max_steps=600, record=True)
    assert out.steps.tolist()[:2] == [600, 600]
    assert out.aborted.tolist() == [True, True, False, False]
    none = _compare(worlds, plans, monkeypatch, max_steps=0)
    assert none.steps.tolist() == [0] * 4 and none.aborted.all() and np.all(none.length_m == 0.0)


def test_generators_end_where_one_numpy_lane_leaves_them(monkeypatch: pytest.MonkeyPatch) -> None:
    # A lane takes one block of UNIFORM_BLOCK = 128 per started 128 steps, as a one-lane numpy
    # flight does: a generator reused after the tour (the gym env does) goes on identically.
    rng = np.random.default_rng(16)
    worlds = [single_node(rng, req_bits=req) for req in (5.0, 20.0, 60.0, 120.0, 200.0)]
    plans = [plan(w, "learning") for w in worlds]
    jit = [np.random.default_rng(40 + i) for i in range(5)]
    steps = fly_tours(worlds, plans, jit, jit=True).steps
    assert len(set((steps // 128).tolist())) > 1  # lanes end in different blocks
    for i in range(5):
        after = jit[i].random()
        alone = np.random.default_rng(40 + i)
        fly_tours([worlds[i]], [plans[i]], [alone], jit=False)
        assert alone.random() == after
        by_hand = np.random.default_rng(40 + i)
        by_hand.random(128 * (1 + (int(steps[i]) - 1) // 128))
        assert by_hand.random() == after


def test_jit_false_selects_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    compiled = batch_module._compiled_module()
    assert compiled is not None
    calls = []

    def spy(*args, **kw):
        calls.append(len(args[0]))
        return real(*args, **kw)

    real = compiled.fly_lanes
    monkeypatch.setattr(compiled, "fly_lanes", spy)
    rng = np.random.default_rng(17)
    worlds = [single_node(rng) for _ in range(3)]
    plans = [plan(w, "learning") for w in worlds]
    _fly(worlds, plans, range(3), jit=False)
    assert calls == [] and not batch_module.compiled_available(False)
    _fly(worlds, plans, range(3), jit=True)
    assert calls == [3] and batch_module.compiled_available(True)
    # Mixed BitGenerator classes (one ctypes next_double per batch) take the numpy path ...
    mixed = [
        np.random.Generator(np.random.PCG64(1)),
        np.random.Generator(np.random.MT19937(1)),
        np.random.Generator(np.random.PCG64(2)),
    ]
    fly_tours(worlds, plans, mixed, jit=True)
    assert calls == [3]


def test_other_bit_generators_compiled(monkeypatch: pytest.MonkeyPatch) -> None:
    # ... and a batch of any single class flies compiled with that class's own stream.
    rng = np.random.default_rng(18)
    worlds = [single_node(rng) for _ in range(4)]
    plans = [plan(w, "learning") for w in worlds]
    for cls in (np.random.MT19937, np.random.Philox, np.random.SFC64):
        _compare(worlds, plans, monkeypatch, bit_generator=cls)


def _import_compiled(env_extra: dict[str, str]) -> str:
    """Import compiled.py in a fresh interpreter (decoration only, no compile); its report."""
    code = textwrap.dedent("""
        import numba
        from sitl_sim.core import compiled
        cache = compiled._fly_kernel._cache
        print(type(cache).__name__, numba.config.CACHE_DIR, getattr(cache, "_cache_path", ""))
    """)
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(env_extra)
    done = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return done.stdout.strip()


def test_unwritable_cache_falls_back_to_temp_then_memory() -> None:
    # NUMBA_CACHE_LOCATOR_CLASSES stands in for a read-only install (as root nothing is
    # read-only): with only the user-provided locator and no NUMBA_CACHE_DIR numba finds no
    # cache; compiled.py must then cache under the temp dir, and without any locator compile in
    # memory, never fail to import.
    kind, cache_dir, path = _import_compiled(
        {"NUMBA_CACHE_LOCATOR_CLASSES": "UserProvidedCacheLocator"}
    ).split()
    assert kind == "FunctionCache" and cache_dir.endswith(f"ferry-numba-{os.getuid()}")
    assert path.startswith(cache_dir)
    kind, *_ = _import_compiled({"NUMBA_CACHE_LOCATOR_CLASSES": "IPythonCacheLocator"}).split()
    assert kind == "NullCache"
