"""A mission whose node order is the REVERSE of the world's, over real UDP on 127.0.0.1.

``ferry-gcs run --connect`` against a ``ferry-sitl serve`` of missions/five_node (started here,
stopped by PID). Discovery maps n5..n1 to components 29..25: after the run each node component
is read back (PARAM_REQUEST_LIST) and must hold the policy of the mission node with its id, and
each node's reported energy must match the same proposal flown in-process (nodes by id).
A mission that leaves a world node out stops before the first tour: exit 2, one line, and no
run folder (the same --out then takes the fixed mission); a resume that fails the map keeps the
logged run byte for byte.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from ferry_gcs.cli import main as gcs_main
from ferry_gcs.config import load_mission
from ferry_gcs.daemon.sitl_process import BundledSitl, free_udp_port
from ferry_gcs.daemon.store import RunStore
from ferry_gcs.daemon.tour_setup import node_param_values
from ferry_gcs.experiments.bridge import fly_plan, plan_from_proposal
from ferry_gcs.geo import enu_to_lat_lon_e7, lat_lon_e7_to_enu
from ferry_gcs.mavlink.link import MavLink
from ferry_gcs.mavlink.params import as_real32
from ferry_gcs.mavlink.vehicle import VehicleClient
from sitl_sim.worldfile import load_world
from tests.daemon.node_missions import FIVE_NODE, five_node_mission

pytestmark = pytest.mark.integration

SEED = 3
WORLD = FIVE_NODE / "world.yaml"


def test_reversed_mission_params_land_on_the_right_nodes(tmp_path: Path) -> None:
    mission_path = five_node_mission(tmp_path, (4, 3, 2, 1, 0))
    port = free_udp_port()
    sitl = BundledSitl(WORLD, port=port, seed=SEED)
    out = tmp_path / "run"
    try:
        sitl.start()
        rc = gcs_main(
            [
                "run",
                str(mission_path),
                "--algorithm",
                "pgrl",
                "--trials",
                "2",
                "--out",
                str(out),
                "--seed",
                str(SEED),
                "--quiet",
                "--connect",
                f"udpin:127.0.0.1:{port}",
            ]
        )
        assert rc == 0
        # The run's link is closed; listen on the same port again and read every node back.
        with MavLink(f"udpin:127.0.0.1:{port}") as link:
            client = VehicleClient(link)  # the spec's timeouts (nothing is lost; a busy machine)
            client.wait_vehicle(10.0)
            held = {c: client.fetch_params(c) for c in range(25, 30)}
    finally:
        assert sitl.stop() == 0

    last = RunStore(out).trials()[-1]
    mapped = {n["id"]: n["component"] for n in last.setup["nodes"]["nodes"]}
    assert last.setup["nodes"]["by_id"] is True
    assert mapped == {"n5": 29, "n4": 28, "n3": 27, "n2": 26, "n1": 25}
    mission = load_mission(mission_path)
    proposal = last.proposal
    for j, node_id in enumerate(mission.node_ids):
        want = {k: as_real32(v) for k, v in node_param_values(proposal.power[j]).items()}
        # Component 25 + w is world node w = n(w+1): it holds mission node j's policy.
        assert held[25 + int(node_id[1:]) - 1] == want, node_id

    loaded = load_world(WORLD)
    world = loaded.world
    reference = RunStore(out).reference()
    assert reference is not None
    # What reached the vehicle: each waypoint through degE7, each policy param through REAL32.
    # With R_T inside the tours' probe-SNR range a node's energy moves by percents for the
    # wire's rounding alone (a served step more or less), so the tour is flown from those.
    wired = dataclasses.replace(
        proposal,
        waypoints_m=tuple(
            lat_lon_e7_to_enu(loaded.origin, *enu_to_lat_lon_e7(loaded.origin, x, y))
            for x, y in proposal.waypoints_m
        ),
        power=tuple(
            dataclasses.replace(
                p,
                **{f: as_real32(getattr(p, f)) for f in ("p_target_frac", "rt_db", "sigma_frac")},
                phi_per_db=as_real32(p.phi_per_db),
            )
            for p in proposal.power
        ),
    )
    plan = plan_from_proposal(mission, world, wired, d_max_m=float(reference.d_max_m))
    flown = fly_plan(world, plan, rng=np.random.default_rng([SEED, last.tour_id]))
    logged = np.array([n.energy_j for n in last.report.nodes])
    # Mission node j is world node 4 - j.
    np.testing.assert_allclose(logged, flown.energy_j[::-1], rtol=1e-5)


def test_a_mission_without_a_world_node_exits_2_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mission_path = five_node_mission(tmp_path, (0, 1, 3, 4))  # n3 left out
    rc = gcs_main(
        [
            "run",
            str(mission_path),
            "--algorithm",
            "pgrl",
            "--trials",
            "1",
            "--out",
            str(tmp_path / "run"),
            "--seed",
            str(SEED),
            "--quiet",
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err == [
        f"ferry-gcs: error: {mission_path}: nodes: the vehicle's node 'n3' "
        "(component 27) is not in the mission; list every node the ferry radio serves"
    ]
    # No run folder is left that --resume would reuse with the wrong mission: fix the mission
    # and run again with the same --out (no --resume).
    assert not (tmp_path / "run").exists()
    fixed = five_node_mission(tmp_path, (0, 1, 2, 3, 4), name="fixed.yaml")
    rc = gcs_main(
        [
            "run",
            str(fixed),
            "--algorithm",
            "pgrl",
            "--trials",
            "1",
            "--out",
            str(tmp_path / "run"),
            "--seed",
            str(SEED),
            "--quiet",
        ]
    )
    assert rc == 0
    store = RunStore(tmp_path / "run")
    assert [t.trial for t in store.trials()] == [0]
    assert load_mission(store.file("mission.yaml")).node_ids == ("n1", "n2", "n3", "n4", "n5")
    assert not store.file("sitl.pid").exists()


def test_a_resume_that_fails_the_node_map_keeps_the_logged_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mission_path = five_node_mission(tmp_path, (4, 3, 2, 1, 0))
    out = tmp_path / "run"
    args = [
        "run",
        str(mission_path),
        "--algorithm",
        "pgrl",
        "--out",
        str(out),
        "--seed",
        str(SEED),
        "--quiet",
    ]
    assert gcs_main(args + ["--trials", "1"]) == 0
    logged = (
        "mission.yaml",
        "seeds.json",
        "reference.json",
        "trials.jsonl",
        "checkpoint.json",
        "metrics.csv",
    )
    before = {n: (out / n).read_bytes() for n in logged}
    # The resumed session's SITL flies a world whose third node answers as n9.
    world = yaml.safe_load(WORLD.read_text())
    world["nodes"][2]["id"] = "n9"
    renamed = tmp_path / "renamed_world.yaml"
    renamed.write_text(yaml.safe_dump(world, sort_keys=False))
    capsys.readouterr()
    rc = gcs_main(args + ["--trials", "2", "--resume", "--world", str(renamed)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err == [
        f"ferry-gcs: error: {out / 'mission.yaml'}: nodes[2].id: 'n3' has no node "
        "component on the vehicle (the vehicle's nodes: n1 (component 25), "
        "n2 (component 26), n9 (component 27), n4 (component 28), "
        "n5 (component 29))"
    ]
    assert {n: (out / n).read_bytes() for n in logged} == before
    assert len((out / "command.txt").read_text().splitlines()) == 2  # the resume is noted
