"""End to end against the real ArduPlane SITL firmware, when it is on this machine.

Runs only when ``ARDUPLANE_SITL`` names an ``arduplane`` binary built for the ``sitl`` board
(ArduPilot's own C++ SITL; ``ARDUPLANE_DEFAULTS`` its defaults file, by default ``plane.parm``
beside it; ``ARDUPLANE_SPEEDUP`` its ``--speedup``, default 10). Nothing of ArduPilot is part of
this project: build it yourself (docs/OPERATIONS.md, "Against ArduPlane's own SITL").

One ArduPlane, fresh working directory (its eeprom.bin, logs/, terrain/) per test, on the ground
at the field-scale mission's origin. The GCS talks to SERIAL0 (UDP), ``ferry-sitl field`` to
SERIAL1 (TCP 5762 + 10·instance): the split layout of docs/OPERATIONS.md. Reference + 3 pgrl
tours from the ground, with no manual step; then the learned .plan and .waypoints exports are
uploaded to the same ArduPlane and read back equal; then, the plane now airborne (circling home
in RTL), a second run is SIGKILLed mid-tour and finished by ``--resume``. A second test sends
the fuzz burst of ``benchmarks/bench_fuzz.py`` (``tests/sitl/fuzz.py``) to ArduPlane and to
``ferry-sitl serve`` and times the first answer to a mission download after it: both answer at
once. A third holds ArduPlane to the mission-protocol transcript that ``ferry-sitl serve`` is
held to (``tests/sitl/transcript.py``). Every process is stopped by its PID.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from ferry_gcs.config import load_mission
from ferry_gcs.daemon.store import REFERENCE, RunStore
from ferry_gcs.mavlink.codec import mismatches
from ferry_gcs.mavlink.link import MavLink
from ferry_gcs.mavlink.messages import MissionItemInt
from ferry_gcs.mavlink.tlog import read_tlog
from ferry_gcs.mavlink.vehicle import VehicleClient
from sitl_sim.vehicle.personality import ARDUPLANE
from tests.patience import patience_s
from tests.sitl.conftest import items, upload
from tests.sitl.fuzz import BurstTiming, time_burst, time_serve_burst
from tests.sitl.transcript import EXPECTED, OLD, mission_protocol_transcript

ROOT = Path(__file__).resolve().parents[2]
MISSION = ROOT / "missions" / "field_scale" / "mission.yaml"
WORLD = ROOT / "missions" / "field_scale" / "world.yaml"
BINARY = os.environ.get("ARDUPLANE_SITL", "")
SPEEDUP = os.environ.get("ARDUPLANE_SPEEDUP", "10")
TRIALS = 3

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(
        not (BINARY and os.access(BINARY, os.X_OK)),
        reason="ARDUPLANE_SITL does not name an arduplane SITL binary",
    ),
]


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _tcp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


def _instance() -> int:
    """An ``-I`` whose TCP ports 5760..5763 (+ 10·I) are free."""
    for k in range(1, 60):
        if all(_tcp_free(5760 + 10 * k + d) for d in range(4)):
            return k
    raise RuntimeError("no free ArduPilot SITL instance ports")


def _stop(proc: subprocess.Popen[bytes], timeout_s: float = 10.0) -> None:
    """SIGTERM (SIGINT for the GCS children is theirs), then SIGKILL, by PID."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout_s)


class Plane:
    """One ArduPlane SITL process and the ports of its links."""

    def __init__(self, workdir: Path) -> None:
        defaults = os.environ.get("ARDUPLANE_DEFAULTS") or str(Path(BINARY).with_name("plane.parm"))
        if not Path(defaults).is_file():
            # ArduPlane PANICs on a missing defaults file and its GCS port stays silent: say why.
            pytest.fail(
                f"ARDUPLANE_DEFAULTS: {defaults} is not a file (set it to the firmware's "
                "Tools/autotest/models/plane.parm)",
                pytrace=False,
            )
        mission = load_mission(MISSION)
        o = mission.origin
        self.instance = _instance()
        self.gcs_port = _free_udp_port()
        self.field_tcp = 5762 + 10 * self.instance
        self.log = open(workdir / "arduplane.log", "wb")
        self.proc = subprocess.Popen(
            [
                BINARY,
                "--model",
                "plane",
                "--speedup",
                SPEEDUP,
                "-I",
                str(self.instance),
                "--defaults",
                defaults,
                "-w",
                "--home",
                f"{o.lat_deg},{o.lon_deg},{o.alt_m},90",
                "--serial0",
                f"udpclient:127.0.0.1:{self.gcs_port}",
            ],
            cwd=workdir,
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )

    def stop(self) -> None:
        _stop(self.proc)
        self.log.close()


@pytest.fixture
def plane(tmp_path: Path) -> Iterator[Plane]:
    p = Plane(tmp_path)
    try:
        yield p
    finally:
        p.stop()


def _field(port: int, plane: Plane, workdir: Path) -> subprocess.Popen[bytes]:
    err = open(workdir / "field.log", "wb")
    deadline_s = time.monotonic() + 60.0
    while not _listening(plane.field_tcp) and time.monotonic() < deadline_s:
        time.sleep(0.5)  # SERIAL1's TCP listener opens once ArduPlane is up
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl_sim",
            "-v",
            "field",
            str(WORLD),
            "--seed",
            "1",
            "--autopilot",
            f"tcp:127.0.0.1:{plane.field_tcp}",
            "--link",
            f"udpin:127.0.0.1:{port}",
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=err,
    )


def _listening(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.5)
        return s.connect_ex(("127.0.0.1", port)) == 0


def _gcs_args(out: Path, plane: Plane, field_port: int, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "ferry_gcs.cli",
        "run",
        str(MISSION),
        "--connect",
        f"udpin:127.0.0.1:{plane.gcs_port}",
        "--field-connect",
        f"udpout:127.0.0.1:{field_port}",
        "--algorithm",
        "pgrl",
        "--trials",
        str(TRIALS),
        "--out",
        str(out),
        "--seed",
        "1",
        "--tour-timeout-s",
        "1200",
        "--quiet",
        *extra,
    ]


def _gcs(out: Path, plane: Plane, field_port: int, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        _gcs_args(out, plane, field_port, *extra), cwd=ROOT, capture_output=True, timeout=3600
    )


def _kill_mid_tour(out: Path, plane: Plane, field_port: int) -> int:
    """Start a run, SIGKILL it halfway through its second tour (timed by the first's wall time);
    returns how many trials it had logged."""
    proc = subprocess.Popen(
        _gcs_args(out, plane, field_port),
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        trials = out / "trials.jsonl"
        deadline_s = time.monotonic() + 1800.0
        while time.monotonic() < deadline_s and proc.poll() is None:
            if trials.exists() and trials.read_text().count("\n") >= 1:
                break
            time.sleep(0.5)
        assert proc.poll() is None, "the run ended before its first trial was logged"
        start_s, end_s = json.loads(trials.read_text().splitlines()[0])["wall_s"]
        time.sleep(0.5 * (float(end_s) - float(start_s)))
        proc.send_signal(signal.SIGKILL)
        proc.wait(30.0)
        return trials.read_text().count("\n")
    finally:
        _stop(proc)


def _named_values(tlog: Path, name: bytes) -> int:
    """How many NAMED_VALUE_INT ``name`` the GCS received (pymavlink reads every type)."""
    from pymavlink import mavutil

    import ferry_dialect

    ferry_dialect.install()
    log = mavutil.mavlink_connection(str(tlog), dialect=ferry_dialect.DIALECT)
    n = 0
    while (msg := log.recv_match(type="NAMED_VALUE_INT", blocking=False)) is not None:
        raw = msg.name if isinstance(msg.name, bytes) else str(msg.name).encode()
        n += raw.split(b"\0", 1)[0] == name
    log.close()
    return n


def _plan_items(path: Path) -> tuple[MissionItemInt, ...]:
    """A QGroundControl .plan as ArduPilot missions are uploaded: home, then its items."""
    plan = json.loads(path.read_text())["mission"]
    lat, lon, alt = plan["plannedHomePosition"]
    items = [
        MissionItemInt(
            seq=0,
            frame=0,
            command=16,
            x=round(lat * 1e7),
            y=round(lon * 1e7),
            z=alt,
            autocontinue=1,
        )
    ]
    for it in plan["items"]:
        p = it["params"]
        items.append(
            MissionItemInt(
                seq=len(items),
                frame=it["frame"],
                command=it["command"],
                param1=p[0],
                param2=p[1],
                param3=p[2],
                param4=p[3],
                x=round(p[4] * 1e7),
                y=round(p[5] * 1e7),
                z=p[6],
                autocontinue=int(it["autoContinue"]),
            )
        )
    return tuple(items)


def _wpl_items(path: Path) -> tuple[MissionItemInt, ...]:
    """A QGC WPL 110 file, read with pymavlink's own loader (what MAVProxy's ``wp load`` uses)."""
    from pymavlink import mavwp

    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    return tuple(
        MissionItemInt(
            seq=k,
            frame=w.frame,
            command=w.command,
            param1=w.param1,
            param2=w.param2,
            param3=w.param3,
            param4=w.param4,
            x=round(w.x * 1e7),
            y=round(w.y * 1e7),
            z=w.z,
            autocontinue=w.autocontinue,
        )
        for k, w in enumerate(loader.wpoints)
    )


def _check_run(store: RunStore) -> None:
    trials = store.trials()
    assert len(trials) == TRIALS and all(t.attempts == 1 for t in trials)
    ref = store.read_json(REFERENCE)
    assert ref is not None
    # Field scale: the Reference tour is ≈ 3.4 km on paper; a real ArduPlane flies more
    # (its wider circle, the turns at a and c, its faster cruise): at least the straight legs.
    assert 2 * 360.0 < ref["length_m"] < 3 * 3400.0
    for t in trials:
        rep = t.to_dict()["report"]
        assert not rep["aborted"] and rep["length_m"] > 720.0


def _sent_items(store: RunStore) -> list[MissionItemInt]:
    return [
        r.msg
        for r in read_tlog(store.file("traffic.tlog"), types=(MissionItemInt,))
        if r.sent and isinstance(r.msg, MissionItemInt)
    ]


def test_tours_from_the_ground_exports_read_back_then_airborne_killed_and_resumed(
    plane: Plane, tmp_path: Path
) -> None:
    field_port = _free_udp_port()
    field = _field(field_port, plane, tmp_path)
    try:
        run = _gcs(tmp_path / "run", plane, field_port)
        assert run.returncode == 0, run.stderr.decode()[-2000:]
        store = RunStore(tmp_path / "run")
        _check_run(store)
        assert sum(it.command == 22 for it in _sent_items(store)) == 1  # took off once
        # The field's lock-step markers never left the bundled SITL pairing: none reached the
        # GCS's autopilot link through ArduPilot's forwarding of broadcasts.
        assert _named_values(store.file("traffic.tlog"), b"FIELD_STEP") == 0
        # ... and it was the real firmware on the other end: ArduPilot's own telemetry
        # (VIBRATION, a common message the bundled SITL never sends).
        assert _received(store.file("traffic.tlog"), "VIBRATION") > 0
        for fmt, reader in (("plan", _plan_items), ("wpl", _wpl_items)):
            path = tmp_path / f"learned.{fmt}"
            export = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "ferry_gcs.cli",
                    "export",
                    str(tmp_path / "run"),
                    "--format",
                    fmt,
                    "--out",
                    str(path),
                ],
                cwd=ROOT,
                capture_output=True,
                timeout=120,
            )
            assert export.returncode == 0, export.stderr.decode()
            items = reader(path)
            with MavLink(f"udpin:127.0.0.1:{plane.gcs_port}") as link:
                client = VehicleClient(link)
                client.wait_vehicle(30.0)
                held = client.upload_mission(items)  # verified by read-back (mismatches)
                assert mismatches(items, held) == [] and len(held) == len(items)
        # The same plane, now airborne (circling home in RTL): a new run starts from the air,
        # is SIGKILLed mid-tour, and `--resume` finishes it.
        out = tmp_path / "airborne"
        logged = _kill_mid_tour(out, plane, field_port)
        assert logged < TRIALS
        resumed = _gcs(out, plane, field_port, "--resume")
        assert resumed.returncode == 0, resumed.stderr.decode()[-2000:]
        again = RunStore(out)
        _check_run(again)
        assert not any(it.command == 22 for it in _sent_items(again))  # no takeoff: airborne
    finally:
        _stop(field)


def _received(tlog: Path, kind: str) -> int:
    """How many ``kind`` messages the GCS received from the autopilot."""
    from pymavlink import mavutil

    import ferry_dialect

    ferry_dialect.install()
    log = mavutil.mavlink_connection(str(tlog), dialect=ferry_dialect.DIALECT)
    n = 0
    while (msg := log.recv_match(type=kind, blocking=False)) is not None:
        n += msg.get_srcComponent() == 1
    log.close()
    return n


def _upload_when_ready(conn: Any, wait_s: float, mission: list[dict] | None = None) -> None:
    """Upload ``mission`` (3 waypoints), again while refused (ArduPlane: NO_SPACE ≈ 1 s after
    boot)."""
    mission = items(3) if mission is None else mission
    deadline_s = time.monotonic() + wait_s
    result = upload(conn, mission, timeout_s=wait_s)
    while result != 0 and time.monotonic() < deadline_s:
        time.sleep(1.0)
        result = upload(conn, mission, timeout_s=wait_s)
    assert result == 0, f"upload refused ({result})"


def _answered_at_once_as_arduplane(timing: BurstTiming) -> None:
    # Within the patience for one plain download measured just before the burst: the count or,
    # while an upload of ours that the burst opened is still open, DENIED (ArduPlane refuses
    # every download during an upload, STATUSTEXT "Mission upload timeout" 8 s after its last
    # item), or that upload's OPERATION_CANCELLED if it timed out just then.
    assert timing.first_answer is not None, timing
    assert timing.first_answer_s <= patience_s(max(timing.plain_download_s)), timing
    assert timing.first_answer == "MISSION_COUNT" or (
        timing.first_answer == "MISSION_ACK" and timing.first_answer_type in (14, 15)
    ), timing
    # And the whole mission back once that upload has timed out: from the barrier's answer
    # (the burst's last COUNT was parsed by then), the 8 s upload timeout, one list request
    # (re-sent every 0.25 s) and the patience of a plain download.
    bound_s = timing.backlog_s + patience_s(
        max(timing.plain_download_s), plus_s=ARDUPLANE.upload_timeout_s + 0.25
    )
    assert timing.download_after_fuzz_s <= bound_s, (timing, bound_s)


def _gcs_socket(plane: Plane) -> Any:
    """A plain pymavlink GCS (255/190) on the socket ArduPlane's SERIAL0 is a UDP client of,
    once ArduPlane's HEARTBEAT is heard (we answer whoever spoke last)."""
    from pymavlink import mavutil  # after ferry_dialect set MAVLink 2 (tests.sitl.conftest)

    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{plane.gcs_port}",
        dialect="ferry",
        source_system=255,
        source_component=190,
    )
    heard = conn.recv_match(
        type="HEARTBEAT", blocking=True, timeout=60.0, condition="HEARTBEAT.get_srcComponent()==1"
    )
    assert heard is not None, "no HEARTBEAT from ArduPlane within 60 s"
    return conn


def test_the_mission_protocol_transcript_is_the_sitls(plane: Plane) -> None:
    # tests/sitl/transcript.py: stray items, a legacy read mid-upload, the upload cancelled by
    # its timeout, the in-place store after it, a read past the end, mission type 255; ferry-sitl
    # serve gives EXPECTED in tests/sitl/test_serve_protocol.py.
    conn = _gcs_socket(plane)
    _upload_when_ready(conn, 60.0, OLD)
    # ArduPlane's protocol timers run on its clock, SPEEDUP times the wall's.
    got = mission_protocol_transcript(
        conn, upload_timeout_s=ARDUPLANE.upload_timeout_s / float(SPEEDUP)
    )
    conn.close()
    assert got == EXPECTED


def test_after_a_fuzz_burst_both_answer_the_next_download_at_once_and_alike(
    plane: Plane, tmp_path: Path
) -> None:
    conn = _gcs_socket(plane)
    _upload_when_ready(conn, 60.0)
    real = time_burst(conn)  # and its mission is the same after the burst (time_burst asserts)
    conn.close()
    assert plane.proc.poll() is None, "ArduPlane died of the burst"
    ours, alive = time_serve_burst(tmp_path)
    assert alive, "ferry-sitl serve died of the burst"
    print(json.dumps({"arduplane": real.to_dict(), "ferry-sitl serve": ours.to_dict()}, indent=1))
    # Once each has worked through the burst (its backlog: the barrier of after_burst), both
    # answer the one list request at once, and alike (ours behaves as ArduPlane 4.6.2 does on
    # an upload left half open: docs/SITL.md, "Mission protocol").
    _answered_at_once_as_arduplane(real)
    _answered_at_once_as_arduplane(ours)
