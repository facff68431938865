"""Records <-> pymavlink objects: every field survives a real pack/parse, strings included."""

from __future__ import annotations

import pytest

import ferry_dialect
from ferry_gcs.errors import ConfigError
from ferry_gcs.mavlink.convert import from_pymavlink, to_pymavlink
from ferry_gcs.mavlink.link import read_signing_key
from ferry_gcs.mavlink.messages import (
    Attitude,
    FerryTourNode,
    GlobalPositionInt,
    MissionItemInt,
    ParamSet,
    ParamValue,
    StatusText,
)

ferry_dialect.install()
from pymavlink.dialects.v20 import ferry  # noqa: E402


def _wire(msg, src=(1, 191)):
    mav = ferry.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
    buf = to_pymavlink(mav, msg).pack(mav)
    return from_pymavlink(ferry.MAVLink(None).parse_char(bytearray(buf)))


@pytest.mark.parametrize(
    "msg",
    [
        ParamSet(target_system=1, target_component=25, param_id="P_TARGET", param_value=0.5),
        ParamValue(
            param_id="SERVE16", param_value=-30.0, param_type=9, param_count=40, param_index=39
        ),
        ParamValue(
            param_id="SIXTEEN_CHARS_ID", param_value=1.0, param_type=9, param_count=1, param_index=0
        ),
        MissionItemInt(
            seq=3,
            frame=6,
            command=17,
            x=-274698123,
            y=1530251456,
            z=3.25,
            param3=-2.5,
            target_system=255,
            target_component=190,
            mission_type=0,
        ),
        FerryTourNode(
            target_system=255,
            target_component=190,
            tour_id=16777215,
            node_index=4,
            node_count=5,
            node_component=29,
            energy_j=4712.123456789,
            delivered_bits=20.000000001,
            req_bits=20.0,
            eligibility_p_target=-1e-9,
            eligibility_rt=123.456,
        ),
        StatusText(severity=4, text="Mission upload timed out"),
        GlobalPositionInt(
            time_boot_ms=123456,
            lat=-274698000,
            lon=1530251000,
            alt=103000,
            relative_alt=3000,
            vx=-150,
            vy=20,
            vz=0,
            hdg=27000,
        ),
        Attitude(time_boot_ms=5, roll=0.5, pitch=0.0, yaw=-1.25, yawspeed=0.125),
    ],
)
def test_records_survive_pack_and_parse(msg) -> None:
    from dataclasses import replace

    assert _wire(msg) == replace(msg, src_system=1, src_component=191)


def test_messages_without_a_record_decode_to_none() -> None:
    mav = ferry.MAVLink(None, srcSystem=1, srcComponent=1)
    buf = mav.vfr_hud_encode(15.0, 15.0, 90, 50, 3.0, 0.0).pack(mav)
    assert from_pymavlink(ferry.MAVLink(None).parse_char(bytearray(buf))) is None


def test_signing_key_file(tmp_path) -> None:
    good = tmp_path / "good.key"
    good.write_text("00" * 31 + "ff\n")
    assert read_signing_key(good) == bytes(31) + b"\xff"
    short = tmp_path / "short.key"
    short.write_text("abcd")
    with pytest.raises(
        ConfigError,
        match=r"short.key: signing key: expected 64 hex characters "
        r"\(32 bytes\), got 4",
    ):
        read_signing_key(short)
    bad = tmp_path / "bad.key"
    bad.write_text("zz" * 32)
    with pytest.raises(ConfigError, match=r"bad.key: signing key: not hexadecimal"):
        read_signing_key(bad)
    with pytest.raises(ConfigError, match=r"missing.key: signing key: cannot read"):
        read_signing_key(tmp_path / "missing.key")
