"""The committed dialect module is exactly what mavgen makes of ferry.xml, and it round-trips."""

from __future__ import annotations

from pathlib import Path

import ferry_dialect
from ferry_dialect.generate import OUT, generate


def test_committed_module_matches_fresh_generation(tmp_path: Path) -> None:
    fresh = generate(tmp_path / "ferry.py")
    assert fresh.read_text() == OUT.read_text(), "run: python -m ferry_dialect.generate"


def test_tour_node_roundtrip_keeps_doubles_exact() -> None:
    ferry_dialect.install()
    from pymavlink.dialects.v20 import ferry

    mav = ferry.MAVLink(None, srcSystem=1, srcComponent=191)
    energy = 1234.5678901234567
    msg = mav.ferry_tour_node_encode(255, 0, 42, 3, 5, 192, energy, 20.000000001, 20.0,
                                     -0.123456789012345, 7.5e-3)
    buf = msg.pack(mav)
    out = ferry.MAVLink(None).parse_char(bytearray(buf))
    assert out.get_type() == "FERRY_TOUR_NODE"
    assert out.tour_id == 42 and out.node_index == 3 and out.energy_j == energy
    assert out.eligibility_p_target == -0.123456789012345


def test_node_info_roundtrip_keeps_the_id_and_index() -> None:
    ferry_dialect.install()
    from pymavlink.dialects.v20 import ferry

    assert ferry.MAVLINK_MSG_ID_FERRY_NODE_INFO == 53404
    mav = ferry.MAVLink(None, srcSystem=1, srcComponent=27)
    buf = mav.ferry_node_info_encode(255, 190, b"n3", 2, 5, 14.0).pack(mav)
    out = ferry.MAVLink(None).parse_char(bytearray(buf))
    assert out.get_type() == "FERRY_NODE_INFO" and out.get_srcComponent() == 27
    # char[16] comes back without its NUL padding; 14.0 is exact in REAL32.
    assert (out.node_id, out.node_index, out.node_count, out.req_bits) == ("n3", 2, 5, 14.0)
