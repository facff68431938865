"""One ``ferry-gcs run``: the run folder, the links, the bundled SITL, the daemon, the plots.

``run_session(options)`` owns every resource it opens and releases them in ``finally``: the
bundled ``ferry-sitl serve`` child is stopped by its PID at exit, on Ctrl-C and on errors alike;
the links (and so traffic.tlog) are closed. Without ``connect`` the GCS listens on
``udpin:127.0.0.1:PORT`` (a free port) BEFORE starting the SITL, which sends ``udpout`` to it.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ferry_dialect.connection import connection_problem
from ferry_gcs.config import MissionSpec, load_mission
from ferry_gcs.config.home import home_problem
from ferry_gcs.daemon.exploit import learned_policy
from ferry_gcs.daemon.records import ReferenceTour, TrialRecord, TrialSummary
from ferry_gcs.daemon.service import DaemonSettings, LearningDaemon
from ferry_gcs.daemon.sitl_process import BundledSitl, free_udp_port
from ferry_gcs.daemon.split_vehicle import SplitVehicle
from ferry_gcs.daemon.store import MISSION, SEEDS, TLOG, ResumePoint, RunStore
from ferry_gcs.daemon.track import GLOBAL_POSITION_INT, position_fixes, track_between
from ferry_gcs.errors import ConfigError, LinkError, NodeMapError
from ferry_gcs.mavlink import commands
from ferry_gcs.mavlink.link import DEFAULT_BAUD, MavLink, read_signing_key
from ferry_gcs.mavlink.machine import Timeouts
from ferry_gcs.mavlink.messages import HomePosition, Message, from_target
from ferry_gcs.mavlink.vehicle import VehicleClient

__all__ = ["RunOptions", "RunOutcome", "draw_plots", "run_session"]

log = logging.getLogger(__name__)

SITL_PID = "sitl.pid"
"""The bundled SITL's PID while it runs (so a supervisor can find it after a GCS crash)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RunOptions:
    """The ``ferry-gcs run`` flags."""

    mission_path: Path
    out: Path
    algorithm: str | None
    """None only with ``exploit_from`` (the source run's algorithm)."""
    trials: int
    seed: int | None = None
    connect: str | None = None
    field_connect: str | None = None
    world: Path | None = None
    resume: bool = False
    signing_key_file: Path | None = None
    sitl_args: tuple[str, ...] = ()
    """Extra ``ferry-sitl serve`` flags for the bundled SITL (``--loss 0.2``)."""
    command: tuple[str, ...] = ()
    """The command line, for command.txt."""
    max_attempts: int = 3
    tour_timeout_s: float = 120.0
    vehicle_return_s: float = 30.0
    connect_timeout_s: float = 20.0
    """Wait for the first autopilot HEARTBEAT [s]."""
    position_interval_s: float = 0.1
    """Requested GLOBAL_POSITION_INT interval (SET_MESSAGE_INTERVAL) for trajectory.png [s].

    10 Hz: ArduPlane refuses intervals shorter than 1.25 main-loop periods (25 ms at its
    50 Hz SCHED_LOOP_RATE), and its SITL's rates run in simulated time (× the speed-up)."""
    ack_timeout_s: float = 1.5
    """Wait for an answer before re-sending (mission spec: 1.5 s; loopback can use less) [s]."""
    item_timeout_s: float = 0.25
    """Wait for each mission item during a download [s]."""
    baud: int = DEFAULT_BAUD
    """Serial line rate of ``--connect``/``--field-connect`` device links [bit/s]."""
    forward: str | None = None
    """Relay the autopilot link here for a live view (QGroundControl, MAVProxy)."""
    forward_read_only: bool = False
    """Drop what the forward peer sends instead of passing it to the vehicle."""
    exploit_from: Path | None = None
    """Exploit mode: fly this run folder's learned mean policy, learning nothing."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RunOutcome:
    """What a finished run left in its folder."""

    trials: list[TrialRecord]
    reference: ReferenceTour
    d_max_m: float
    store: RunStore


class _NewRun:
    """A fresh run whose folder becomes a run only once the vehicle's nodes are mapped.

    The links, the bundled SITL and its log need the folder before the nodes can be asked for
    their ids, but mission.yaml, seeds.json and command.txt (what ``--resume`` reuses) are
    written by ``create`` once the node map is established. On a ``NodeMapError`` before that
    ``discard`` removes what the session left (its traffic.tlog, sitl.log) and the folder if
    this session made it, so the operator fixes the mission and re-runs with the same --out.
    """

    def __init__(
        self,
        store: RunStore,
        *,
        mission: MissionSpec,
        command: Sequence[str],
        seeds: dict[str, Any],
    ) -> None:
        store.check_new()  # refuse a folder holding a run before any link or SITL starts
        self.store = store
        self.mission = mission
        self.command = tuple(command)
        self.seeds = seeds
        self.created = False
        self._had_folder = store.path.exists()
        self._had = set(os.listdir(store.path)) if self._had_folder else set()
        store.path.mkdir(parents=True, exist_ok=True)

    def create(self, nodes: Any) -> None:
        """Write the run's identity files (the ``on_mapped`` hook of ``LearningDaemon.run``)."""
        self.store.create(mission=self.mission, command=self.command, seeds=self.seeds)
        self.created = True

    def discard(self) -> None:
        """Remove what this session added to the folder (nothing was flown, no run exists)."""
        if self.created:
            return
        path = self.store.path
        for name in sorted(set(os.listdir(path)) - self._had):
            if (path / name).is_file():
                (path / name).unlink()
        if not self._had_folder:
            with contextlib.suppress(OSError):  # not empty: someone else wrote there; keep it
                path.rmdir()
        log.info("%s: no run started (the mission's nodes do not match the vehicle's)", path)


def _open_store(
    opts: RunOptions,
) -> tuple[MissionSpec, RunStore, Any, dict[str, Any], Path, _NewRun | None]:
    """The mission, the store, where to resume, the seeds, the mission file flown, and for a
    fresh run the ``_NewRun`` that writes the folder once the nodes are mapped."""
    store = RunStore(opts.out)
    if opts.resume and not store.file(SEEDS).exists():
        # Killed before the run folder was complete: nothing was flown, so start it afresh.
        log.warning("%s: no run to resume yet; starting it", opts.out)
    elif opts.resume:
        point = store.resume(command=opts.command)
        mission = load_mission(store.file(MISSION))
        return mission, store, point, store.seeds(), store.file(MISSION), None
    mission = load_mission(opts.mission_path)
    seed = opts.seed if opts.seed is not None else (mission.seed or 0)
    seeds: dict[str, Any] = {
        "gcs": seed,
        "sitl": None if opts.connect else seed,
        "algorithm": opts.algorithm,
        "trials": opts.trials,
    }
    if opts.exploit_from is not None:
        policy = learned_policy(opts.exploit_from, mission)
        if opts.algorithm is not None and opts.algorithm != policy["algorithm"]:
            raise ConfigError(
                f"{opts.exploit_from}: --exploit: the run learned "
                f"--algorithm {policy['algorithm']}, not {opts.algorithm}"
            )
        seeds.update(algorithm=policy["algorithm"], exploit=policy)
    elif opts.algorithm is None:
        raise ConfigError("--algorithm: required (unless --exploit RUN_DIR)")
    new = _NewRun(store, mission=mission, command=opts.command, seeds=seeds)
    return (
        mission,
        store,
        ResumePoint(trials=(), checkpoint=None, reference=None),
        seeds,
        opts.mission_path,
        new,
    )


def _world_path(opts: RunOptions, mission: MissionSpec) -> Path:
    world = opts.world or mission.world_path
    if world is None:
        raise ConfigError(
            f"{opts.mission_path}: world: the mission names no world; "
            "give --world WORLD or --connect URL"
        )
    return Path(world)


@contextlib.contextmanager
def _links(
    opts: RunOptions, mission: MissionSpec, store: RunStore, seeds: dict[str, Any]
) -> Iterator[tuple[VehicleClient | SplitVehicle, BundledSitl | None]]:
    key = read_signing_key(opts.signing_key_file) if opts.signing_key_file else None
    with contextlib.ExitStack() as stack:
        _merge_session_tlogs(store)
        stack.callback(_merge_session_tlogs, store)
        sitl: BundledSitl | None = None
        if opts.connect:
            url = opts.connect
        else:
            port = free_udp_port()
            url = f"udpin:127.0.0.1:{port}"
        link = MavLink(
            url,
            signing_key=key,
            tlog_path=_tlog_path(store, "autopilot"),
            baud=opts.baud,
            forward=opts.forward,
            forward_read_only=opts.forward_read_only,
        )
        stack.callback(link.close)
        if not opts.connect:
            extra = list(opts.sitl_args)
            if opts.signing_key_file:
                extra += ["--signing-key-file", str(opts.signing_key_file)]
            sitl = BundledSitl(
                _world_path(opts, mission),
                port=port,
                seed=int(seeds["sitl"]),
                extra_args=extra,
                log_path=store.file("sitl.log"),
            )
            stack.callback(_stop_sitl, sitl, store)
            sitl.start()
            store.file(SITL_PID).write_text(f"{sitl.pid}\n", encoding="utf-8")
        timeouts = Timeouts(
            ack_s=opts.ack_timeout_s, item_s=min(opts.item_timeout_s, opts.ack_timeout_s)
        )
        client = VehicleClient(link, timeouts=timeouts)
        if opts.field_connect:
            field = MavLink(
                opts.field_connect,
                signing_key=key,
                tlog_path=_tlog_path(store, "field"),
                baud=opts.baud,
            )
            stack.callback(field.close)
            yield (
                SplitVehicle(autopilot=client, field=VehicleClient(field, timeouts=timeouts)),
                sitl,
            )
        else:
            yield client, sitl


def _stop_sitl(sitl: BundledSitl, store: RunStore) -> None:
    sitl.stop()
    store.file(SITL_PID).unlink(missing_ok=True)


def _tlog_path(store: RunStore, which: str) -> Path:
    # The link truncates its tlog on open, so each session logs to a part file that is
    # appended to the run's tlog when the session ends (or, after a SIGKILL, when it resumes).
    return store.file(f"{which}.session.tlog")


def _merge_session_tlogs(store: RunStore) -> None:
    for which, final in (("autopilot", TLOG), ("field", "traffic-field.tlog")):
        part = _tlog_path(store, which)
        if not part.exists():
            continue
        with open(store.file(final), "ab") as out:
            out.write(part.read_bytes())
            out.flush()
            os.fsync(out.fileno())
        part.unlink()


def run_session(
    opts: RunOptions,
    *,
    on_trial: Callable[[TrialSummary], None] | None = None,
    before_attempt: Callable[[int, int], None] | None = None,
    on_sitl: Callable[[BundledSitl | None], None] | None = None,
) -> RunOutcome:
    """Open (or resume) the run folder, connect, fly the remaining trials, draw the plots."""
    for flag, url in (
        ("--connect", opts.connect),
        ("--field-connect", opts.field_connect),
        ("--forward", opts.forward),
    ):
        # Checked before anything opens: a typo is one line and exit 2, not a traceback.
        problem = None if url is None else connection_problem(url)
        if problem is not None:
            raise ConfigError(f"{flag}: {problem}")
    mission, store, point, seeds, mission_file, new = _open_store(opts)
    settings = DaemonSettings(
        algorithm=str(seeds["algorithm"]),
        trials=opts.trials,
        seed=int(seeds["gcs"]),
        max_attempts=opts.max_attempts,
        tour_timeout_s=opts.tour_timeout_s,
        vehicle_return_s=opts.vehicle_return_s,
        exploit=seeds.get("exploit"),
    )
    if opts.resume and opts.algorithm is not None and opts.algorithm != settings.algorithm:
        raise ConfigError(
            f"{opts.out}: the run uses --algorithm {settings.algorithm}, not {opts.algorithm}"
        )
    try:
        with _links(opts, mission, store, seeds) as (vehicle, sitl):
            if on_sitl is not None:
                on_sitl(sitl)
            vehicle.wait_vehicle(opts.connect_timeout_s)
            _check_home(vehicle, mission, mission_file)
            _request_position_stream(vehicle, opts.position_interval_s)
            daemon = LearningDaemon(
                mission,
                store,
                vehicle,
                settings,
                on_trial=on_trial,
                before_attempt=before_attempt,
                mission_file=str(mission_file),
            )
            trials = daemon.run(point, on_mapped=new.create if new is not None else None)
    except NodeMapError:
        # After the links closed (tlog merged, SITL stopped). A resume keeps everything.
        if new is not None:
            new.discard()
        raise
    assert daemon.reference is not None
    draw_plots(store, mission, trials, daemon.reference)
    return RunOutcome(
        trials=trials, reference=daemon.reference, d_max_m=daemon.d_max_m, store=store
    )


HOME_WAIT_S = 5.0
"""How long a session waits for the vehicle's HOME_POSITION [s] (the SITL streams it every 5 s)."""
HOME_POSITION = 242


def _check_home(
    vehicle: VehicleClient | SplitVehicle, mission: MissionSpec, mission_file: Path
) -> None:
    """``ConfigError`` (exit 2, both positions and the distance) when the vehicle's home is
    far from the mission's origin (``config.home``); a vehicle that reports no home within
    ``HOME_WAIT_S`` is flown with one warning."""
    client = vehicle.autopilot if isinstance(vehicle, SplitVehicle) else vehicle
    homes: list[HomePosition] = []

    def listener(msg: Message) -> None:
        if isinstance(msg, HomePosition) and from_target(msg, client.autopilot):
            homes.append(msg)

    client.link.add_listener(listener)
    try:
        client.link.run(
            commands.request_message(
                HOME_POSITION, target=client.autopilot, timeouts=client.timeouts
            ),
            timeout_s=10.0,
        )
    except LinkError:
        pass  # not every autopilot answers the request; it may still stream HOME_POSITION
    end_s = time.monotonic() + HOME_WAIT_S
    while not homes and (left_s := end_s - time.monotonic()) > 0:
        client.link.recv((HomePosition,), left_s)
    if not homes:
        log.warning(
            "the vehicle sent no HOME_POSITION within %.0f s: its home is not checked "
            "against the mission's origin",
            HOME_WAIT_S,
        )
        return
    home = homes[-1]
    problem = home_problem(
        mission, home.latitude * 1e-7, home.longitude * 1e-7, where=str(mission_file)
    )
    if problem is not None:
        raise ConfigError(problem)


POSITION_FALLBACK_S = 0.25
"""The interval asked for when the vehicle refuses the first one (4 Hz, any main loop)."""


def _request_position_stream(
    vehicle: VehicleClient | SplitVehicle, interval_s: float
) -> float | None:
    """Ask for GLOBAL_POSITION_INT every ``interval_s`` (the trajectory plot's fixes).

    The COMMAND_ACK is checked: a refused interval (ArduPlane: DENIED when faster than its
    loop allows) is asked again at ``POSITION_FALLBACK_S``. Returns the accepted interval,
    None (one warning) when neither was accepted.
    """
    client = vehicle.autopilot if isinstance(vehicle, SplitVehicle) else vehicle
    tries = [interval_s] + ([POSITION_FALLBACK_S] if interval_s < POSITION_FALLBACK_S else [])
    problem: LinkError | None = None
    for k, ask_s in enumerate(tries):
        try:
            client.link.run(
                commands.set_message_interval(
                    GLOBAL_POSITION_INT, ask_s, target=client.autopilot, timeouts=client.timeouts
                ),
                timeout_s=10.0,
            )
            if k:
                log.info(
                    "position stream: %g s refused (%s); %g s accepted", interval_s, problem, ask_s
                )
            return ask_s
        except commands.CommandRejected as exc:
            problem = exc
        except LinkError as exc:
            problem = exc
            break
    log.warning("position stream not set (the trajectory plot will be sparse): %s", problem)
    return None


def draw_plots(
    store: RunStore,
    mission: MissionSpec,
    trials: Sequence[TrialRecord],
    reference: ReferenceTour,
    *,
    world: Path | None = None,
) -> None:
    """learning.png and trajectory.png (Reference and last tour, from received telemetry).

    ``world``: the world file the bundled SITL flew (default: the mission's ``world:``), read
    for the true node positions only; a run against a real vehicle has none to draw.
    """
    from ferry_gcs.daemon.maps import true_node_positions
    from ferry_gcs.daemon.plots import (  # matplotlib: slow import
        LearningSeries,
        TrajectoryView,
        plot_learning,
        plot_trajectory,
    )

    seeds = store.seeds() if store.file(SEEDS).exists() else {}
    algorithm = str(seeds.get("algorithm", "?"))
    ref_len = float(reference.length_m)
    if trials:
        plot_learning(
            store.file("learning.png"),
            LearningSeries(
                trial=[int(t.trial) + 1 for t in trials],
                energy_ratio=[t.summary.energy_ratio for t in trials],
                length_ratio=[t.summary.length_ratio for t in trials],
                overrun=[bool(t.summary.overrun) for t in trials],
                d_max_ratio=float(reference.d_max_m) / ref_len,
                reference_energy_j=float(reference.energy_j),
                reference_length_m=ref_len,
                algorithm=algorithm,
                mission=mission.name,
            ),
        )
    fixes = position_fixes(store.file(TLOG), mission.origin)
    tracks = {"Reference": track_between(fixes, *reference.wall_s)}
    learned = flown = reference.waypoints_m
    title = f"{algorithm} on {mission.name}: the Reference tour"
    if trials:
        last = trials[-1]
        n = int(last.trial) + 1
        tracks[f"tour {n} (last)"] = track_between(fixes, *last.wall_s)
        learned = [list(w) for w in last.theta_waypoints_after_m]
        flown = [list(w) for w in last.setup["waypoints_m"]]
        title = (
            f"{algorithm} on {mission.name}: tour {n} (last), energy "
            f"{last.summary.energy_ratio:.2f}, length "
            f"{last.summary.length_ratio:.2f} (× Reference)"
        )
    fence = mission.geofence
    bundled = seeds.get("sitl") is not None
    true_m = true_node_positions(world or mission.world_path, mission) if bundled else None
    plot_trajectory(
        store.file("trajectory.png"),
        TrajectoryView(
            tracks=tracks,
            nodes_assumed_m=[n.assumed_position_m for n in mission.nodes],
            nodes_true_m=true_m,
            learned_m=learned,
            flown_m=flown,
            loiter_radius_m=mission.loiter_radius_m,
            start_m=mission.start_m,
            end_m=mission.end_m,
            fence_polygon_m=fence.polygon_m if fence is not None else (),
            fence_radius_m=fence.max_radius_m if fence is not None else None,
            title=title,
            node_ids=mission.node_ids,
        ),
    )
