"""``ferry-gcs log``: a tlog dumped with the ferry dialect decoded, directions and filters."""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import pytest

import ferry_dialect
from ferry_dialect.v20 import ferry as dialect
from ferry_gcs.cli import main

T0 = 1_800_000_000.0  # 2027-01-15T08:00:00Z


def _write(path: Path) -> None:
    ferry_dialect.install()
    radio = dialect.MAVLink(None, srcSystem=1, srcComponent=191)
    gcs = dialect.MAVLink(None, srcSystem=255, srcComponent=190)
    out = bytearray()

    def rec(t_s: float, msg: Any, mav: Any, sent: bool) -> None:
        usec = (int(t_s * 1e6) & ~3) | (3 if sent else 0)
        out.extend(struct.pack(">Q", usec) + msg.pack(mav))

    rec(T0, dialect.MAVLink_ferry_tour_report_request_message(1, 191, 7), gcs, True)
    rec(
        T0 + 0.5,
        dialect.MAVLink_ferry_tour_summary_message(255, 190, 7, 61.25, 60.0, 119.0, 4, 1),
        radio,
        False,
    )
    rec(T0 + 0.6, dialect.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), gcs, True)
    path.write_bytes(bytes(out))


def test_ferry_messages_by_name_with_direction_and_time(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _write(tmp_path / "traffic.tlog")
    assert main(["log", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        "2027-01-15T08:00:00.000000+00:00 > 255/190 FERRY_TOUR_REPORT_REQUEST "
        "{target_system=1, target_component=191, tour_id=7}",
        "2027-01-15T08:00:00.500000+00:00 < 1/191 FERRY_TOUR_SUMMARY {target_system=255, "
        "target_component=190, tour_id=7, length_m=61.25, duration_s=60.0, d_max_m=119.0, "
        "flags=4, node_count=1, nonce=0}",
        "2027-01-15T08:00:00.600000+00:00 > 255/190 HEARTBEAT {type=6, autopilot=8, "
        "base_mode=0, custom_mode=0, system_status=4, mavlink_version=3}",
    ]
    assert "UNKNOWN" not in "".join(lines)


def test_types_filter_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(tmp_path / "t.tlog")
    assert main(["log", str(tmp_path / "t.tlog"), "--types", "ferry_tour_summary", "--json"]) == 0
    (line,) = capsys.readouterr().out.splitlines()
    rec = json.loads(line)
    assert rec["type"] == "FERRY_TOUR_SUMMARY" and rec["sent"] is False
    assert rec["src"] == [1, 191] and rec["length_m"] == 61.25 and rec["tour_id"] == 7


def test_no_tlog_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", str(tmp_path), "--link", "field"]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"ferry-gcs: error: {tmp_path / 'traffic-field.tlog'}: missing: no field "
        f"traffic logged in {tmp_path}\n"
    )


def test_an_unknown_type_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _write(tmp_path / "traffic.tlog")
    assert main(["log", str(tmp_path), "--types", "HEARTBEAT,FERRY_TOUR_SUMARY"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ferry-gcs: error: --types: FERRY_TOUR_SUMARY: not a message of")
    assert err.count("\n") == 1


def test_types_filter_reads_the_same_packets_as_the_full_parse(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--types takes the framed path (tlog.read_tlog's); the lines are the full parse's."""
    _write(tmp_path / "traffic.tlog")
    assert main(["log", str(tmp_path)]) == 0
    every = capsys.readouterr().out.splitlines()
    assert main(["log", str(tmp_path), "--types", "HEARTBEAT,FERRY_TOUR_SUMMARY"]) == 0
    some = capsys.readouterr().out.splitlines()
    assert some == [
        line for line in every if " HEARTBEAT " in line or " FERRY_TOUR_SUMMARY " in line
    ]
    assert len(some) == 2
