"""World files: load, dipole normalisation, dump -> load equality, shipped files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sitl_sim import SimInputError
from sitl_sim.core.problems import generate_problem
from sitl_sim.core.spec import NoiseSource, RadioSpec
from sitl_sim.worldfile import GeoOrigin, dump_world, load_world

ORIGIN = GeoOrigin(lat_deg=40.13, lon_deg=-105.24, alt_m=1690.0)
WORLD = """version: 1
name: w
origin: {lat_deg: 40.13, lon_deg: -105.24, alt_m: 1690.0}
start_m: [-20, 0]
end_m: [20, 0]
radio: {path_loss_exp: 3, noise_w: 1.0e-3}
nodes:
  - {id: n1, position_m: [1.0, 2.0], dipole: [0.0, 3.0, 4.0], req_bits: 20}
"""


def test_defaults_and_normalised_dipole(tmp_path: Path) -> None:
    path = tmp_path / "world.yaml"
    path.write_text(WORLD)
    loaded = load_world(path)
    world = loaded.world
    assert loaded.origin == ORIGIN
    # [0, 3, 4] / |[0, 3, 4]| = [0, 0.6, 0.8]
    assert world.nodes[0].dipole == pytest.approx((0.0, 0.6, 0.8), abs=1e-15)
    assert world.radio.path_loss_exp == 3.0 and world.radio.noise_w == 1e-3
    assert world.radio.p_max_w == 150.0 and world.aircraft.speed_mps == 1.0  # spec defaults
    assert world.start_m == (-20.0, 0.0) and world.noise_sources == ()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dump_then_load_is_equal(tmp_path: Path, seed: int) -> None:
    world = generate_problem("five-node", rng=np.random.default_rng(seed)).world
    sources = (NoiseSource(position_m=(1.0, 2.0, 3.5), power_w=0.25),)
    world = type(world)(
        name=world.name, radio=world.radio, aircraft=world.aircraft, nodes=world.nodes,
        noise_sources=sources, start_m=world.start_m, end_m=world.end_m,
    )  # fmt: skip
    path = tmp_path / "w.yaml"
    dump_world(world, ORIGIN, path, header="a header")
    again = load_world(path)
    assert again.world == world  # exact: dipoles already unit are kept bit for bit
    assert again.origin == ORIGIN
    assert path.read_text().startswith("# a header\nversion: 1\n")


def test_error_names_the_file_and_field(tmp_path: Path) -> None:
    path = tmp_path / "w.yaml"
    path.write_text(WORLD.replace("req_bits: 20", "req_bits: 0"))
    with pytest.raises(SimInputError, match=r"w\.yaml: nodes\[0\]\.req_bits: must be > 0, got 0$"):
        load_world(path)


def test_a_world_file_without_sigmoid_noise_means_eq13_as_printed(tmp_path: Path) -> None:
    # Written before RadioSpec.sigmoid_noise existed (WORLD's radio section, or none at all):
    # the nodes' std is σ, as then; the default (today's model) only where the file says so.
    path = tmp_path / "world.yaml"
    path.write_text(WORLD)
    assert load_world(path).world.radio.sigmoid_noise is False
    path.write_text(WORLD.replace("radio: {path_loss_exp: 3, noise_w: 1.0e-3}\n", ""))
    assert load_world(path).world.radio.sigmoid_noise is False
    path.write_text(WORLD.replace("noise_w: 1.0e-3}", "noise_w: 1.0e-3, sigmoid_noise: true}"))
    assert load_world(path).world.radio.sigmoid_noise is True
    assert RadioSpec().sigmoid_noise is True  # what the lab, generate and new files fly
    # A file written now says what it means: the default round-trips.
    world = generate_problem("single-node", rng=np.random.default_rng(4)).world
    dump_world(world, ORIGIN, path)
    assert "sigmoid_noise: true" in path.read_text()
    assert load_world(path).world == world
