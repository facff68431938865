"""The committed dialect module is exactly what mavgen makes of ferry.xml, and it round-trips."""

from __future__ import annotations

from pathlib import Path
from typing import Any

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
    msg = mav.ferry_tour_node_encode(
        255, 0, 42, 3, 5, 192, energy, 20.000000001, 20.0, -0.123456789012345, 7.5e-3
    )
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


def _pre_nonce_module(tmp_path: Path) -> Any:
    # The dialect as it was before the nonce extension: the same XML without <extensions/>.
    import importlib.util
    import re

    old_xml = tmp_path / "ferry.xml"
    text = (Path(ferry_dialect.__file__).parent / "ferry.xml").read_text()
    old_xml.write_text(
        re.sub(r"\s*<extensions/>\s*<field[^>]*name=\"nonce\">[^<]*</field>", "", text)
    )
    assert "nonce" not in old_xml.read_text()
    path = generate(tmp_path / "ferry_old.py", xml_path=old_xml)
    spec = importlib.util.spec_from_file_location("ferry_old", path)
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def test_the_nonce_extension_stays_readable_both_ways(tmp_path: Path) -> None:
    ferry_dialect.install()
    from pymavlink.dialects.v20 import ferry

    old = _pre_nonce_module(tmp_path)
    # Same message ids and CRC extras: an extension field does not enter the CRC.
    for name in ("FERRY_TOUR_SUMMARY", "FERRY_TOUR_NODE"):
        new_cls = ferry.mavlink_map[getattr(ferry, f"MAVLINK_MSG_ID_{name}")]
        old_cls = old.mavlink_map[getattr(old, f"MAVLINK_MSG_ID_{name}")]
        assert new_cls.crc_extra == old_cls.crc_extra
    nonce = 0xFEDCBA987654
    new_mav = ferry.MAVLink(None, srcSystem=1, srcComponent=191)
    buf = new_mav.ferry_tour_summary_encode(255, 0, 42, 59.5, 59.5, -1.0, 4, 1, nonce).pack(new_mav)
    # An old reader takes the new frame and sees every field it knows.
    seen = old.MAVLink(None).parse_char(bytearray(buf))
    assert seen.get_type() == "FERRY_TOUR_SUMMARY" and seen.tour_id == 42
    assert (seen.length_m, seen.node_count) == (59.5, 1)
    # A new reader takes an old frame: the nonce reads 0 ("none set").
    old_mav = old.MAVLink(None, srcSystem=1, srcComponent=191)
    buf = old_mav.ferry_tour_node_encode(255, 0, 42, 0, 1, 25, 12.5, 20.0, 20.0, 0.25, -0.5).pack(
        old_mav
    )
    got = ferry.MAVLink(None).parse_char(bytearray(buf))
    assert got.get_type() == "FERRY_TOUR_NODE" and got.energy_j == 12.5 and got.nonce == 0
    # And the new frame round-trips its nonce (48 bits, exact).
    buf = new_mav.ferry_tour_node_encode(
        255, 0, 42, 0, 1, 25, 12.5, 20.0, 20.0, 0.25, -0.5, nonce
    ).pack(new_mav)
    assert ferry.MAVLink(None).parse_char(bytearray(buf)).nonce == nonce
