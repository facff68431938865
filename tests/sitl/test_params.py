"""The parameter protocol of one component: list, read by name/index, set with echo."""

from __future__ import annotations

from types import SimpleNamespace

from sitl_sim.vehicle.params import ParamSpec, ParamTable


def msg(kind: str, **fields: object) -> SimpleNamespace:
    ns = SimpleNamespace(**fields)
    ns.get_type = lambda: kind
    return ns


def table(seen: list) -> ParamTable:
    return ParamTable(
        [
            ParamSpec(name="P_TARGET", default=1.0, lo=0.0, hi=1.0),
            ParamSpec(name="TOUR_ID", default=0.0, lo=0.0, hi=16777215.0, integer=True),
            ParamSpec(name="D_MAX_M", default=0.0, lo=1e-9, allow_zero=True),
            ParamSpec(name="NODE_COUNT", default=5.0, read_only=True),
        ],
        component=25,
        on_set=lambda n, v: seen.append((n, v)),
    )


def test_list_read_and_set_echo() -> None:
    seen: list = []
    t = table(seen)
    out = t.on_message(msg("PARAM_REQUEST_LIST"))
    assert [o.fields["param_id"] for o in out] == [
        b"P_TARGET",
        b"TOUR_ID",
        b"D_MAX_M",
        b"NODE_COUNT",
    ]
    assert {o.fields["param_count"] for o in out} == {4}
    by_index = t.on_message(msg("PARAM_REQUEST_READ", param_id=b"", param_index=3))
    assert by_index[0].fields["param_value"] == 5.0
    by_name = t.on_message(msg("PARAM_REQUEST_READ", param_id="TOUR_ID", param_index=-1))
    assert by_name[0].fields["param_index"] == 1
    echo = t.on_message(msg("PARAM_SET", param_id=b"P_TARGET", param_value=0.3))
    # Stored as the float32 the wire carries: 0.3 -> 0.30000001192092896.
    assert echo[0].fields["param_value"] == 0.30000001192092896 == t["P_TARGET"]
    assert seen == [("P_TARGET", 0.30000001192092896)]


def test_refused_sets_echo_the_old_value() -> None:
    seen: list = []
    t = table(seen)
    for name, value in [
        ("P_TARGET", 1.5),
        ("P_TARGET", float("nan")),
        ("TOUR_ID", 2.5),
        ("TOUR_ID", -1.0),
        ("NODE_COUNT", 3.0),
        ("D_MAX_M", -4.0),
    ]:
        out = t.on_message(msg("PARAM_SET", param_id=name.encode(), param_value=value))
        assert out[0].name == "param_value" and out[0].fields["param_value"] == t[name]
        assert out[1].name == "statustext"
    assert seen == []
    assert (
        t.on_message(msg("PARAM_SET", param_id=b"D_MAX_M", param_value=0.0))[0].fields[
            "param_value"
        ]
        == 0.0
    )
    assert t.on_message(msg("PARAM_SET", param_id=b"NOPE", param_value=1.0))[0].name == "statustext"
    assert t.on_message(msg("PARAM_REQUEST_READ", param_id=b"NOPE", param_index=-1)) == []
