"""Bus messages: encode/decode round trips, malformed messages refused, out-of-order setpoints dropped."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from swarmpaint.bus import fleet_codec, messages
from swarmpaint.bus.node import _Latest
from swarmpaint.errors import InputDataError
from swarmpaint.swarm.formations import Figure, Shape

finite = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(n=st.integers(0, 40), data=st.data())
def test_setpoints_and_state_round_trip(n: int, data: st.DataObject) -> None:
    p = data.draw(arrays(np.float64, (n, 3), elements=finite))
    v = data.draw(arrays(np.float64, (n, 3), elements=finite))
    a = data.draw(arrays(np.bool_, (n,)))
    w = data.draw(arrays(np.bool_, (n,)))
    problems = data.draw(st.lists(st.text(max_size=20), max_size=3))
    sp = messages.decode_setpoints(
        messages.encode_setpoints(messages.Setpoints(7, 1.5, 3, p, v, a))
    )
    assert (sp.seq, sp.t_s, sp.offset) == (7, 1.5, 3)
    np.testing.assert_array_equal(sp.positions_m, p)
    np.testing.assert_array_equal(sp.velocities_mps, v)
    np.testing.assert_array_equal(sp.active, a)
    st_msg = messages.decode_state(
        messages.encode_state(messages.State(9, 2.0, 0, p, v, a, w, problems))
    )
    np.testing.assert_array_equal(st_msg.withdrawn, w)
    np.testing.assert_array_equal(st_msg.airborne, a)
    assert st_msg.problems == problems


@pytest.mark.parametrize(
    ("payload", "match"),
    [
        (b"", "shorter than its header"),
        (b"XXXX" + bytes(40), "not b'SPB1'"),
        (
            messages.encode_setpoints(
                messages.Setpoints(1, 0.0, 0, np.zeros((2, 3)), np.zeros((2, 3)), np.ones(2, bool))
            )[:-3],
            "needs",
        ),
        (messages.encode_stop(1, 0.0), "expected a setpoints message"),
        (
            messages.encode_setpoints(
                messages.Setpoints(
                    1, 0.0, 0, np.full((1, 3), np.nan), np.zeros((1, 3)), np.ones(1, bool)
                )
            ),
            "NaN",
        ),
    ],
)
def test_malformed_setpoints_are_refused(payload: bytes, match: str) -> None:
    with pytest.raises(InputDataError, match=match):
        messages.decode_setpoints(payload)


def test_a_node_applies_only_newer_setpoints_for_its_own_drones() -> None:
    now = [0.0]
    latest = _Latest(offset=2, count=2, monotonic=lambda: now[0], renumber_after_s=0.5)

    def send(seq: int, offset: int = 2, n: int = 2, x: float = 0.0) -> None:
        p = np.full((n, 3), x)
        latest.on_setpoints(
            messages.encode_setpoints(
                messages.Setpoints(seq, 0.0, offset, p, p * 0, np.ones(n, bool))
            )
        )

    send(5, x=1.0)
    send(4, x=2.0)  # out of order: dropped
    send(6, offset=0, x=3.0)  # another node's drones
    send(7, n=3, x=4.0)
    latest.on_setpoints(b"garbage")
    now[0] = 0.25
    msg, age_s = latest.get()
    assert msg is not None
    assert msg.seq == 5
    assert msg.positions_m[0, 0] == 1.0
    assert age_s == 0.25
    c = latest.counters
    assert (c.applied, c.out_of_order, c.foreign, c.malformed) == (1, 1, 2, 1)


def test_a_node_follows_a_restarted_flight_process_that_counts_from_1_again() -> None:
    """A node ignored a new flight process until its count passed the old one's (50 a second
    times the old one's lifetime), and then its drones climbed with no new command. One forged
    message numbered far ahead silenced the real flight process for the rest of the run."""
    now = [0.0]
    latest = _Latest(offset=0, count=1, monotonic=lambda: now[0], renumber_after_s=0.5)

    def send(seq: int, x: float) -> None:
        p = np.full((1, 3), x)
        latest.on_setpoints(
            messages.encode_setpoints(messages.Setpoints(seq, 0.0, 0, p, p * 0, np.ones(1, bool)))
        )

    send(90_000, 1.0)
    now[0] = 0.4
    send(1, 2.0)  # within the hold time: out of order, as before
    assert latest.get()[0].seq == 90_000  # type: ignore[union-attr]
    now[0] = 0.6
    send(1, 3.0)  # after the hold time without any: a new count
    send(2, 4.0)
    msg, _ = latest.get()
    assert msg is not None
    assert (msg.seq, msg.positions_m[0, 0]) == (2, 4.0)
    assert latest.counters.out_of_order == 1


def test_a_node_stops_its_motors_only_on_a_well_formed_stop_newer_than_its_setpoints() -> None:
    latest = _Latest(offset=0, count=1, monotonic=lambda: 0.0, renumber_after_s=0.5)
    p = np.zeros((1, 3))
    latest.on_setpoints(
        messages.encode_setpoints(messages.Setpoints(5, 0.0, 0, p, p, np.ones(1, bool)))
    )
    for stray in (b"\x00", b"", b"garbage that is long enough for a header....", _setpoints(9)):
        latest.on_stop(stray)
    latest.on_stop(messages.encode_stop(4, 0.0))  # replayed: older than the setpoints
    latest.on_stop(messages.encode_stop(9, 0.0) + b"x")  # a stop with a tail
    assert not latest.stop.is_set()
    assert latest.counters.stops_dropped == 6
    latest.on_stop(messages.encode_stop(6, 0.0))
    assert latest.stop.is_set()


def _setpoints(seq: int) -> bytes:
    p = np.zeros((1, 3))
    return messages.encode_setpoints(messages.Setpoints(seq, 0.0, 0, p, p, np.ones(1, bool)))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_state_message_with_nan_or_infinity_is_refused(bad: float) -> None:
    p = np.zeros((2, 3))
    for positions, velocities, t_s in ((p + bad, p, 0.0), (p, p + bad, 0.0), (p, p, bad)):
        msg = messages.State(1, t_s, 0, positions, velocities, np.ones(2, bool), np.zeros(2, bool))
        with pytest.raises(InputDataError, match="bus state holds NaN or infinity"):
            messages.decode_state(messages.encode_state(msg))


def test_a_zenoh_configuration_file_is_the_base_and_a_bad_one_is_named(tmp_path: object) -> None:
    from pathlib import Path

    from swarmpaint.bus.zenoh_session import open_session
    from swarmpaint.config import BusConfig
    from swarmpaint.errors import ConfigError

    folder = Path(str(tmp_path))
    good = folder / "zenoh.json5"
    good.write_text('{ "scouting": { "gossip": { "enabled": true } } }', encoding="utf-8")
    session = open_session(
        BusConfig(endpoint="tcp/127.0.0.1:0", zenoh_config=str(good)), listen=True
    )
    session.close()
    bad = folder / "bad.json5"
    bad.write_text("{ not json5 ", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"bus\.zenoh_config = .*bad\.json5.* cannot be read"):
        open_session(BusConfig(zenoh_config=str(bad)), listen=True)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"endpoint": "nonsense"}, r"bus\.endpoint = 'nonsense' is not a Zenoh endpoint"),
        ({"swarm": "a/b"}, r"bus\.swarm = 'a/b': use 1-64 letters"),
        ({"operator": "al ice"}, r"bus\.operator = 'al ice'"),
        ({"hold_after_s": 2.0, "land_after_s": 1.0}, r"bus\.land_after_s = 1\.0 must exceed"),
    ],
)
def test_bad_bus_settings_are_refused_when_the_configuration_loads(
    changes: dict[str, object], match: str
) -> None:
    from swarmpaint.config import Config
    from swarmpaint.errors import ConfigError

    with pytest.raises(ConfigError, match=match):
        Config().replace("bus", **changes)


def test_a_drawn_figure_crosses_the_bus_as_its_unit_slots() -> None:
    figure, _ = Figure.from_slots([[0.0, 0.0, 1.0], [0.5, 0.0, 1.5], [1.0, 0.0, 1.0]], "heart")
    data = json.loads(json.dumps(fleet_codec.layout_json(figure)))
    back = fleet_codec.layout_from_json(data)
    assert isinstance(back, Figure)
    assert back.label == "heart"
    np.testing.assert_allclose(back.unit_m, figure.unit_m)
    assert fleet_codec.layout_from_json(fleet_codec.layout_json(Shape.SQUARE)) == "square"
    assert fleet_codec.layout_json(None) is None
    with pytest.raises(InputDataError, match="formation figure must be finite"):
        fleet_codec.layout_from_json({"figure": [[1.0, 2.0]]})
