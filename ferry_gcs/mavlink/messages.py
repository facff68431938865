"""Plain frozen dataclasses for every MAVLink message the ground station sends or receives.

The sans-I/O machines (``mission_protocol``, ``params``, ``commands``, ``report``) consume and
produce these; only ``convert`` turns them into pymavlink objects. Field names are exactly
pymavlink's (so conversion is mechanical); ``src_system``/``src_component`` are filled in on
receipt and ignored on send. Strings (``param_id``, ``text``, ``node_id``) are ``str``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import ClassVar

__all__ = [
    "BY_NAME",
    "Attitude",
    "CommandAck",
    "CommandLong",
    "FerryNodeInfo",
    "FerryTourNode",
    "FerryTourReportAck",
    "FerryTourReportRequest",
    "FerryTourSummary",
    "GlobalPositionInt",
    "Heartbeat",
    "HomePosition",
    "Message",
    "MissionAck",
    "MissionClearAll",
    "MissionCount",
    "MissionCurrent",
    "MissionItemInt",
    "MissionItemReached",
    "MissionRequest",
    "MissionRequestInt",
    "MissionRequestList",
    "ParamRequestList",
    "ParamRequestRead",
    "ParamSet",
    "ParamValue",
    "SetMode",
    "StatusText",
    "SysStatus",
    "Target",
    "addressed_to",
    "from_target",
    "same_record",
    "wire_fields",
]

MAV_PARAM_TYPE_REAL32 = 9


@dataclass(frozen=True, slots=True, kw_only=True)
class Target:
    """A MAVLink endpoint: system id and component id (component 0 = every component)."""

    system: int
    component: int


@dataclass(frozen=True, slots=True, kw_only=True)
class Message:
    """Base of all wire records: who sent it (filled in on receipt only)."""

    NAME: ClassVar[str] = ""
    src_system: int = 0
    src_component: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class Heartbeat(Message):
    """HEARTBEAT (0)."""

    NAME: ClassVar[str] = "HEARTBEAT"
    type: int
    autopilot: int
    base_mode: int = 0
    custom_mode: int = 0
    system_status: int = 0
    mavlink_version: int = 3


@dataclass(frozen=True, slots=True, kw_only=True)
class StatusText(Message):
    """STATUSTEXT (253): the vehicle's human-readable complaints."""

    NAME: ClassVar[str] = "STATUSTEXT"
    severity: int
    text: str


@dataclass(frozen=True, slots=True, kw_only=True)
class SysStatus(Message):
    """SYS_STATUS (1), the sensor bit fields only (MAV_SYS_STATUS_SENSOR).

    ArduPilot reports its pre-arm checks as bit 0x10000000 (MAV_SYS_STATUS_PREARM_CHECK):
    present, enabled when arming checks are on, healthy once they pass (or when armed).
    """

    NAME: ClassVar[str] = "SYS_STATUS"
    onboard_control_sensors_present: int
    onboard_control_sensors_enabled: int
    onboard_control_sensors_health: int


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionCount(Message):
    """MISSION_COUNT (44)."""

    NAME: ClassVar[str] = "MISSION_COUNT"
    target_system: int
    target_component: int
    count: int
    mission_type: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionRequestInt(Message):
    """MISSION_REQUEST_INT (51)."""

    NAME: ClassVar[str] = "MISSION_REQUEST_INT"
    target_system: int
    target_component: int
    seq: int
    mission_type: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionRequest(Message):
    """MISSION_REQUEST (40), deprecated: answered exactly like MISSION_REQUEST_INT (spec)."""

    NAME: ClassVar[str] = "MISSION_REQUEST"
    target_system: int
    target_component: int
    seq: int
    mission_type: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionItemInt(Message):
    """MISSION_ITEM_INT (73): also the codec's mission item record.

    ``x``/``y`` are latitude/longitude [degE7] in the global frames; ``z`` is altitude [m].
    """

    NAME: ClassVar[str] = "MISSION_ITEM_INT"
    seq: int
    frame: int
    command: int
    x: int
    y: int
    z: float
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    current: int = 0
    autocontinue: int = 1
    mission_type: int = 0
    target_system: int = 0
    target_component: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionAck(Message):
    """MISSION_ACK (47); ``type`` is a MAV_MISSION_RESULT."""

    NAME: ClassVar[str] = "MISSION_ACK"
    target_system: int
    target_component: int
    type: int
    mission_type: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionRequestList(Message):
    """MISSION_REQUEST_LIST (43)."""

    NAME: ClassVar[str] = "MISSION_REQUEST_LIST"
    target_system: int
    target_component: int
    mission_type: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionClearAll(Message):
    """MISSION_CLEAR_ALL (45)."""

    NAME: ClassVar[str] = "MISSION_CLEAR_ALL"
    target_system: int
    target_component: int
    mission_type: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionCurrent(Message):
    """MISSION_CURRENT (42): the seq the vehicle flies to next; ``mission_state`` 5 = COMPLETE."""

    NAME: ClassVar[str] = "MISSION_CURRENT"
    seq: int
    total: int = 0
    mission_state: int = 0
    mission_mode: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class MissionItemReached(Message):
    """MISSION_ITEM_REACHED (46)."""

    NAME: ClassVar[str] = "MISSION_ITEM_REACHED"
    seq: int


@dataclass(frozen=True, slots=True, kw_only=True)
class ParamSet(Message):
    """PARAM_SET (23)."""

    NAME: ClassVar[str] = "PARAM_SET"
    target_system: int
    target_component: int
    param_id: str
    param_value: float
    param_type: int = MAV_PARAM_TYPE_REAL32


@dataclass(frozen=True, slots=True, kw_only=True)
class ParamValue(Message):
    """PARAM_VALUE (22): the answer to every PARAM_* request (and the echo of a set)."""

    NAME: ClassVar[str] = "PARAM_VALUE"
    param_id: str
    param_value: float
    param_type: int
    param_count: int
    param_index: int


@dataclass(frozen=True, slots=True, kw_only=True)
class ParamRequestRead(Message):
    """PARAM_REQUEST_READ (20): by name when ``param_index`` is -1, else by index."""

    NAME: ClassVar[str] = "PARAM_REQUEST_READ"
    target_system: int
    target_component: int
    param_id: str
    param_index: int = -1


@dataclass(frozen=True, slots=True, kw_only=True)
class ParamRequestList(Message):
    """PARAM_REQUEST_LIST (21)."""

    NAME: ClassVar[str] = "PARAM_REQUEST_LIST"
    target_system: int
    target_component: int


@dataclass(frozen=True, slots=True, kw_only=True)
class CommandLong(Message):
    """COMMAND_LONG (76); ``confirmation`` counts re-sends (0 first)."""

    NAME: ClassVar[str] = "COMMAND_LONG"
    target_system: int
    target_component: int
    command: int
    confirmation: int = 0
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    param5: float = 0.0
    param6: float = 0.0
    param7: float = 0.0


@dataclass(frozen=True, slots=True, kw_only=True)
class CommandAck(Message):
    """COMMAND_ACK (77); ``result`` is a MAV_RESULT."""

    NAME: ClassVar[str] = "COMMAND_ACK"
    command: int
    result: int
    progress: int = 0
    result_param2: int = 0
    target_system: int = 0
    target_component: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class SetMode(Message):
    """SET_MODE (11), deprecated but what ArduPilot and our SITL take besides DO_SET_MODE."""

    NAME: ClassVar[str] = "SET_MODE"
    target_system: int
    base_mode: int
    custom_mode: int


@dataclass(frozen=True, slots=True, kw_only=True)
class GlobalPositionInt(Message):
    """GLOBAL_POSITION_INT (33): lat/lon [degE7], alt/relative_alt [mm], v [cm/s], hdg [cdeg]."""

    NAME: ClassVar[str] = "GLOBAL_POSITION_INT"
    time_boot_ms: int
    lat: int
    lon: int
    alt: int
    relative_alt: int
    vx: int = 0
    vy: int = 0
    vz: int = 0
    hdg: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class HomePosition(Message):
    """HOME_POSITION (242): the vehicle's home, latitude/longitude [degE7], altitude [mm]."""

    NAME: ClassVar[str] = "HOME_POSITION"
    latitude: int
    longitude: int
    altitude: int


@dataclass(frozen=True, slots=True, kw_only=True)
class Attitude(Message):
    """ATTITUDE (30): roll/pitch/yaw [rad] and their rates [rad/s]."""

    NAME: ClassVar[str] = "ATTITUDE"
    time_boot_ms: int
    roll: float
    pitch: float
    yaw: float
    rollspeed: float = 0.0
    pitchspeed: float = 0.0
    yawspeed: float = 0.0


@dataclass(frozen=True, slots=True, kw_only=True)
class FerryTourSummary(Message):
    """FERRY_TOUR_SUMMARY (53400); ``d_max_m`` is -1 when there is none."""

    NAME: ClassVar[str] = "FERRY_TOUR_SUMMARY"
    target_system: int
    target_component: int
    tour_id: int
    length_m: float
    duration_s: float
    d_max_m: float
    flags: int
    node_count: int
    nonce: int = 0
    """Extension: the attempt's nonce (radio params NONCE_HI·2^24 + NONCE_LO); 0 = none."""


@dataclass(frozen=True, slots=True, kw_only=True)
class FerryTourNode(Message):
    """FERRY_TOUR_NODE (53401): one node's part of a tour report."""

    NAME: ClassVar[str] = "FERRY_TOUR_NODE"
    target_system: int
    target_component: int
    tour_id: int
    node_index: int
    node_count: int
    node_component: int
    energy_j: float
    delivered_bits: float
    req_bits: float
    eligibility_p_target: float
    eligibility_rt: float
    nonce: int = 0
    """Extension: the attempt's nonce, as in FERRY_TOUR_SUMMARY."""


@dataclass(frozen=True, slots=True, kw_only=True)
class FerryTourReportRequest(Message):
    """FERRY_TOUR_REPORT_REQUEST (53402)."""

    NAME: ClassVar[str] = "FERRY_TOUR_REPORT_REQUEST"
    target_system: int
    target_component: int
    tour_id: int


@dataclass(frozen=True, slots=True, kw_only=True)
class FerryTourReportAck(Message):
    """FERRY_TOUR_REPORT_ACK (53403)."""

    NAME: ClassVar[str] = "FERRY_TOUR_REPORT_ACK"
    target_system: int
    target_component: int
    tour_id: int


@dataclass(frozen=True, slots=True, kw_only=True)
class FerryNodeInfo(Message):
    """FERRY_NODE_INFO (53404): the identity of the node component that sends it."""

    NAME: ClassVar[str] = "FERRY_NODE_INFO"
    target_system: int
    target_component: int
    node_id: str
    node_index: int
    node_count: int
    req_bits: float


BY_NAME: dict[str, type[Message]] = {
    cls.NAME: cls
    for cls in (
        Heartbeat,
        StatusText,
        SysStatus,
        MissionCount,
        MissionRequestInt,
        MissionRequest,
        MissionItemInt,
        MissionAck,
        MissionRequestList,
        MissionClearAll,
        MissionCurrent,
        MissionItemReached,
        ParamSet,
        ParamValue,
        ParamRequestRead,
        ParamRequestList,
        CommandLong,
        CommandAck,
        SetMode,
        GlobalPositionInt,
        HomePosition,
        Attitude,
        FerryTourSummary,
        FerryTourNode,
        FerryTourReportRequest,
        FerryTourReportAck,
        FerryNodeInfo,
    )
}
"""MAVLink message name -> record class, for the conversion at the edge."""


def same_record(a: Message, b: Message) -> bool:
    """``a`` and ``b`` carry the same values (a re-send): as ``==``, but a NaN equals a NaN
    (a NaN re-sent is the same record, not a conflicting one)."""
    if type(a) is not type(b):
        return False
    for name in (f.name for f in fields(a)):
        x, y = getattr(a, name), getattr(b, name)
        if x != y and not (isinstance(x, float) and isinstance(y, float) and x != x and y != y):
            return False
    return True


def wire_fields(msg: Message) -> dict[str, object]:
    """The fields that go on the wire (everything but the receipt-only source ids)."""
    return {
        f.name: getattr(msg, f.name)
        for f in fields(msg)
        if f.name not in ("src_system", "src_component")
    }


def from_target(msg: Message, target: Target) -> bool:
    """True when ``msg`` came from ``target`` (component 0 in ``target`` matches any)."""
    if msg.src_system != target.system:
        return False
    return target.component == 0 or msg.src_component == target.component


def addressed_to(msg: Message, us: Target) -> bool:
    """True when ``msg`` is for ``us``: broadcast (0) or our ids; untargeted messages always."""
    system = getattr(msg, "target_system", 0)
    component = getattr(msg, "target_component", 0)
    return system in (0, us.system) and component in (0, us.component)
