"""Session recordings in MCAP: written by a real demo run, read back, cut, replayed, converted."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from mcap.reader import make_reader
from mcap.writer import Writer

from swarmpaint import __version__
from swarmpaint.app.cli import main
from swarmpaint.app.recordings.messages import (
    CHANNELS,
    TOPIC_ACTIONS,
    TOPIC_COMMANDS,
    TOPIC_FLEET,
    TOPIC_GESTURES,
    TOPIC_HANDS,
    VERSION_KEY,
)
from swarmpaint.app.recordings.reader import SessionRecording, read_session
from swarmpaint.app.recordings.replay import (
    ScaledClock,
    compare,
    from_landmarks,
    play_fleet,
    replay_config,
    rerun,
)
from swarmpaint.app.recordings.writer import FLUSH_S, METADATA_NAME, TOPIC_LOG, TOPIC_SCENE
from swarmpaint.config import Config, to_dict
from swarmpaint.errors import InputDataError
from swarmpaint.experiments.make_demo_recording import DEMO_COMMANDS, bundled_demo_path
from swarmpaint.swarm.fleet import FleetPhase, FleetState
from swarmpaint.vehicles.clock import SimClock

DT_S = 1.0 / Config().swarm.control_rate_hz


@pytest.fixture(scope="module")
def demo_mcap(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The bundled demo run headless with ``--record``: a complete session recording."""
    out = tmp_path_factory.mktemp("demo")
    status = main(["demo", "--headless", "--out", str(out), "--record", str(out / "demo.mcap")])
    assert status == 0
    return out / "demo.mcap"


@pytest.fixture(scope="module")
def demo(demo_mcap: Path) -> SessionRecording:
    return read_session(demo_mcap)


def test_a_demo_recording_holds_every_stage_and_the_configuration(
    demo_mcap: Path, demo: SessionRecording
) -> None:
    report = json.loads((demo_mcap.parent / "report.json").read_text(encoding="utf-8"))
    assert not demo.truncated
    assert demo.bytes_read == demo.size_bytes == demo_mcap.stat().st_size
    assert not demo_mcap.with_name("demo.mcap.partial").exists()
    ticks = round(demo.end_s / DT_S) + 1  # one fleet state a tick, the first at 0 s
    assert demo.end_s == pytest.approx(report["duration_s"])
    assert demo.counts[TOPIC_FLEET] == ticks
    assert demo.counts[TOPIC_HANDS] == demo.counts[TOPIC_GESTURES] == report["frames"]
    assert [c.name for c in demo.of(TOPIC_COMMANDS)] == list(DEMO_COMMANDS)
    assert all(c.accepted for c in demo.of(TOPIC_COMMANDS))
    assert demo.counts[TOPIC_LOG] == len(DEMO_COMMANDS)
    assert demo.counts[TOPIC_SCENE] == pytest.approx(ticks * 20 / 50, abs=2)
    assert demo.metadata["swarmpaint_version"] == __version__
    assert json.loads(demo.metadata["config"]) == json.loads(json.dumps(to_dict(Config())))
    assert demo.config == Config()
    states = demo.of(TOPIC_FLEET)
    assert min(s.min_separation_m for s in states) == pytest.approx(
        report["min_separation_m"], abs=1e-4
    )


def test_every_channel_declares_its_schema_and_version(demo_mcap: Path) -> None:
    with demo_mcap.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    by_topic = {c.topic: c for c in summary.channels.values()}
    assert set(CHANNELS) - set(by_topic) == {TOPIC_ACTIONS}  # no operator action in the demo
    for topic in set(CHANNELS) & set(by_topic):
        spec, channel = CHANNELS[topic], by_topic[topic]
        assert channel.message_encoding == "json"
        assert channel.metadata[VERSION_KEY] == str(spec.version)
        schema = summary.schemas[channel.schema_id]
        assert (schema.name, schema.encoding) == (spec.schema_name, "jsonschema")
        assert json.loads(schema.data)["required"] == sorted(spec.properties)
    assert summary.schemas[by_topic[TOPIC_SCENE].schema_id].name == "foxglove.SceneUpdate"
    assert summary.schemas[by_topic[TOPIC_LOG].schema_id].name == "foxglove.Log"


def test_replaying_the_recording_reproduces_its_commands_phases_and_flight(
    demo: SessionRecording,
) -> None:
    cfg = replay_config(demo)
    run = rerun(demo, cfg, SimClock())
    comparison = compare(demo, run)
    assert comparison.commands_match
    assert comparison.phases_match
    assert comparison.max_time_shift_s == 0.0
    assert comparison.recorded_phases[:3] == ["landed", "taking_off", "hovering"]
    assert run.trace.phases == [str(s.phase) for s in demo.of(TOPIC_FLEET)]
    assert run.result.frames == demo.counts[TOPIC_HANDS]


def test_a_recording_cut_anywhere_replays_up_to_its_last_complete_chunk(
    demo_mcap: Path, demo: SessionRecording, tmp_path: Path
) -> None:
    data = demo_mcap.read_bytes()
    with demo_mcap.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    start_ns = int(demo.metadata["start_unix_ns"])
    spans_s = [(c.message_end_time - c.message_start_time) / 1e9 for c in chunks]
    assert max(spans_s) <= FLUSH_S + DT_S  # a crash loses at most about a second
    for fraction in (0.23, 0.5, 0.81):
        cut = int(len(data) * fraction)
        whole = [c for c in chunks if c.chunk_start_offset + c.chunk_length <= cut]
        path = tmp_path / f"cut{fraction}.mcap"
        path.write_bytes(data[:cut])
        recording = read_session(path)
        assert recording.truncated
        assert "cut off" in recording.describe()
        assert recording.end_s == pytest.approx((whole[-1].message_end_time - start_ns) / 1e9)
        assert recording.bytes_read <= cut
        assert recording.counts[TOPIC_FLEET] == pytest.approx(recording.end_s / DT_S + 1)
        run = rerun(recording, replay_config(recording), SimClock())
        comparison = compare(recording, run)
        assert comparison.commands_match
        assert comparison.phases_match
        assert run.result.duration_s == pytest.approx(recording.end_s + DT_S)
        assert len(comparison.recorded) == sum(
            c.t_s <= recording.end_s for c in demo.of(TOPIC_COMMANDS)
        )


def test_the_cli_says_how_much_of_a_cut_recording_it_replayed(
    demo_mcap: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(demo_mcap.read_bytes()[: demo_mcap.stat().st_size // 3])
    assert main(["replay", str(cut), "--headless", "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "the file is cut off" in out
    assert "commands: " in out
    assert "the same" in out
    report = json.loads((tmp_path / "r" / "report.json").read_text(encoding="utf-8"))
    assert report["replay"]["truncated"] is True
    assert report["replay"]["commands_match"] is True


def _foreign_mcap(path: Path, version: str, with_metadata: bool) -> Path:
    """An MCAP file written by the plain ``mcap`` library, as another program would."""
    with path.open("wb") as fh:
        writer = Writer(fh)
        writer.start()
        if with_metadata:
            cfg = json.dumps(to_dict(Config()))
            meta = {"format": "swarmpaint-session", "format_version": "1", "config": cfg}
            writer.add_metadata(METADATA_NAME, {**meta, "start_unix_ns": "0", "meta": "{}"})
        schema = writer.register_schema("swarmpaint.FleetState", "jsonschema", b"{}")
        channel = writer.register_channel(TOPIC_FLEET, "json", schema, {VERSION_KEY: version})
        writer.add_message(channel, 0, b"{}", 0)
        writer.finish()  # type: ignore[no-untyped-call]
    return path


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"hello, not a recording\n", "is not an MCAP file"),
        (b"", "is not an MCAP file"),
        (b"\x89MCAP0\r\n\x01", "cut off inside its header"),
        (b"\x1f\x8b\x08\x00", "is a landmark recording"),
        ("foreign", "not a SwarmPaint recording"),
        ("version 2", "holds swarmpaint.FleetState version 2; this SwarmPaint reads"),
    ],
)
def test_a_bad_file_is_one_clear_error_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes | str, message: str
) -> None:
    path = tmp_path / "bad.mcap"
    if content == "foreign":
        _foreign_mcap(path, "1", with_metadata=False)
    elif content == "version 2":
        _foreign_mcap(path, "2", with_metadata=True)
    else:
        assert isinstance(content, bytes)
        path.write_bytes(content)
    with pytest.raises(InputDataError, match=message):
        read_session(path)
    assert main(["replay", str(path), "--headless", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert message in err[0]
    assert err[0].startswith("swarmpaint replay: error:")


def _edited_copy(
    source: Path,
    path: Path,
    metadata: dict[str, str] | None = None,
    message: Any = None,
    until_ns: int | None = None,
) -> Path:
    """``source`` copied with the plain ``mcap`` library, its SwarmPaint metadata updated by
    ``metadata`` and its messages by ``message(topic, obj, log_ns) -> (obj, log_ns)``, and only
    the messages logged up to ``until_ns`` kept, as a hand-edited file, another program's writer
    or a run stopped then would leave it."""
    with source.open("rb") as fh, path.open("wb") as out:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        writer = Writer(out)
        writer.start()
        for record in reader.iter_metadata():
            changed = {**record.metadata, **(metadata or {})}
            writer.add_metadata(
                record.name, changed if record.name == METADATA_NAME else dict(record.metadata)
            )
        schemas = {
            s.id: writer.register_schema(s.name, s.encoding, s.data)
            for s in summary.schemas.values()
        }
        channels = {
            c.id: writer.register_channel(
                c.topic, c.message_encoding, schemas.get(c.schema_id, 0), c.metadata
            )
            for c in summary.channels.values()
        }
        for _, channel, msg in reader.iter_messages(log_time_order=False):
            data, log_ns = msg.data, msg.log_time
            if until_ns is not None and log_ns > until_ns:
                continue
            if message is not None and channel.message_encoding == "json":
                obj, log_ns = message(channel.topic, json.loads(data), log_ns)
                data = json.dumps(obj).encode()
            writer.add_message(channels[channel.id], log_ns, data, log_ns)
        writer.finish()  # type: ignore[no-untyped-call]
    return path


def _at(topic: str, field: str, value: Any, after_s: float = 20.0) -> Any:
    """A message edit: ``field`` of ``topic``'s messages after ``after_s`` becomes ``value``."""

    def edit(t: str, obj: dict[str, Any], log_ns: int) -> tuple[dict[str, Any], int]:
        late = obj.get(CHANNELS[t].time_field, 0) > after_s if t in CHANNELS else False
        return ({**obj, field: value} if t == topic and late else obj), log_ns

    return edit


def _far_stamp(t: str, obj: dict[str, Any], log_ns: int) -> tuple[dict[str, Any], int]:
    return obj, log_ns + (10**16 if t == "/swarmpaint/mode" else 0)


@pytest.mark.parametrize(
    ("metadata", "message", "needle"),
    [
        ({"start_unix_ns": "abc"}, None, "metadata 'start_unix_ns' = 'abc' is not a whole number"),
        ({"start_unix_ns": ""}, None, "metadata 'start_unix_ns' = '' is not a whole number"),
        ({"start_unix_ns": "²"}, None, "metadata 'start_unix_ns' = '²' is not a whole number"),
        (
            None,
            _far_stamp,
            "s after the recording's start, outside 0..recording.max_duration_s = 86400 s",
        ),
        (
            None,
            _at(TOPIC_HANDS, "tick_s", "1"),
            "edited.mcap: /swarmpaint/hands: bad swarmpaint.HandFrame message: tick_s = '1': expected a finite",
        ),
        (
            None,
            _at(TOPIC_GESTURES, "confidence", 10**400),
            "edited.mcap: /swarmpaint/gestures: bad swarmpaint.Gesture message: int too large",
        ),
        (None, _at(TOPIC_FLEET, "time_s", None), "time_s = None: expected a finite number"),
        (None, _at(TOPIC_FLEET, "time_s", "1"), "time_s = '1': expected a finite number"),
        (
            None,
            _at(TOPIC_HANDS, "tick_s", 1.0),
            "is before the previous message's 20; the file was edited or written by another",
        ),
    ],
)
def test_an_edited_or_foreign_written_recording_is_one_line_naming_what_is_wrong(
    demo_mcap: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    metadata: dict[str, str] | None,
    message: Any,
    needle: str,
) -> None:
    path = _edited_copy(demo_mcap, tmp_path / "edited.mcap", metadata, message)
    with pytest.raises(InputDataError, match=re.escape(needle)):
        read_session(path)
    assert main(["replay", str(path), "--headless", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert needle in err[0]


def test_a_plain_copy_reads_as_the_original(
    demo_mcap: Path, demo: SessionRecording, tmp_path: Path
) -> None:
    copy = read_session(_edited_copy(demo_mcap, tmp_path / "copy.mcap"))
    assert not copy.truncated
    assert copy.counts == demo.counts
    assert copy.end_s == demo.end_s


def test_a_recording_stopped_in_flight_replays_to_its_end_as_the_same_run(
    demo_mcap: Path, demo: SessionRecording, tmp_path: Path
) -> None:
    """Ctrl-C or SIGTERM ends a run with the swarm in the air, and the file is closed whole. Its
    re-run stops where it stopped; it does not fly on until the lost hand lands the swarm."""
    stop_ns = int(demo.metadata["start_unix_ns"]) + 30 * 10**9
    stopped = read_session(_edited_copy(demo_mcap, tmp_path / "stopped.mcap", until_ns=stop_ns))
    assert not stopped.truncated
    assert stopped.of(TOPIC_FLEET)[-1].airborne.any()
    run = rerun(stopped, replay_config(stopped), SimClock())
    comparison = compare(stopped, run)
    assert comparison.commands_match
    assert comparison.phases_match
    assert run.result.duration_s == pytest.approx(stopped.end_s + DT_S)
    assert len(comparison.recorded) == sum(c.t_s <= 30.0 for c in demo.of(TOPIC_COMMANDS))


def test_damage_inside_a_whole_file_is_refused_not_replayed_as_a_cut_file(
    demo_mcap: Path, tmp_path: Path
) -> None:
    data = bytearray(demo_mcap.read_bytes())
    data[len(data) // 2] ^= 0xFF  # a flipped byte in a chunk: its CRC fails
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(
        InputDataError, match=r"damaged\.mcap is damaged after byte \d+ .*use an undamaged copy"
    ):
        read_session(path)
    path.write_bytes(bytes(data[: len(data) * 3 // 4]))  # the same damage in a file cut off later
    assert read_session(path).truncated


def test_record_refuses_a_name_that_is_not_mcap(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    assert (
        main(["demo", "--headless", "--out", str(out), "--record", str(tmp_path / "x.json")]) == 2
    )


def test_the_converted_demo_recording_is_the_demo_run_frame_for_frame(
    demo: SessionRecording, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    converted = tmp_path / "demo.mcap"
    assert main(["replay", "--convert", str(bundled_demo_path()), "--out", str(converted)]) == 0
    recording = read_session(converted)
    assert recording.meta["source"] == "landmarks"
    ours, theirs = recording.of(TOPIC_HANDS), demo.of(TOPIC_HANDS)
    assert [h.tick_s for h in ours] == [h.tick_s for h in theirs]
    for a, b in zip(ours, theirs, strict=True):
        assert a.frame.timestamp_s == b.frame.timestamp_s
        assert len(a.frame.hands) == len(b.frame.hands)
        for ha, hb in zip(a.frame.hands, b.frame.hands, strict=True):
            np.testing.assert_array_equal(ha.landmarks_norm, hb.landmarks_norm)
    capsys.readouterr()
    out = tmp_path / "r"
    assert main(["replay", str(converted), "--headless", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert report["command_names"] == list(DEMO_COMMANDS)
    assert report["replay"]["recorded_commands"] == []
    # nothing recorded to compare with: neither "DIFFERENT" nor a match
    assert report["replay"]["commands_match"] is None
    assert report["replay"]["phases_match"] is None
    printed = capsys.readouterr().out
    assert "11 re-run: the recording holds hand observations alone, no commands to" in printed
    assert "DIFFERENT" not in printed
    assert main(["replay", str(converted), "--fleet-only", "--no-browser", "--port", "0"]) == 2
    assert "holds no fleet state to play back" in capsys.readouterr().err


def test_a_landmark_recording_replays_as_the_demo_runs_it() -> None:
    recording = from_landmarks(bundled_demo_path(), Config())
    run = rerun(recording, Config(), SimClock())
    assert [c.name for c in run.trace.outcomes if c.accepted] == list(DEMO_COMMANDS)


def test_fleet_playback_shows_the_recorded_flight_on_the_operator_screen(
    demo: SessionRecording, page_screen: Any
) -> None:
    screen = page_screen
    clock = SimClock()
    shown = play_fleet(demo, screen, ScaledClock(4.0, clock))
    assert shown == len(screen.snapshots) == pytest.approx(demo.end_s * 20 + 1, abs=1)
    assert clock.now_s() == pytest.approx(demo.end_s / 4.0)
    states = {round(s.time_s, 6): s for s in demo.of(TOPIC_FLEET)}
    for snap in screen.snapshots[::50]:
        state = states[round(snap["t_s"], 6)]
        np.testing.assert_allclose(snap["drones"]["positions_m"], state.positions_m)
        assert snap["phase"] == str(state.phase)
    modes = [s["mode"] for s in screen.snapshots]
    assert [m for i, m in enumerate(modes) if i == 0 or m != modes[i - 1]] == [
        "landed", "taking_off", "hover", "draw", "fly_path", "hover", "formation", "hover",
        "landing", "landed",
    ]  # fmt: skip
    flying = [s for s in screen.snapshots if s["phase"] == "following_path"]
    assert flying
    assert all(s["path"]["processed_m"] for s in flying)


def test_fleet_playback_shows_each_ticks_events_with_that_ticks_fleet(
    demo: SessionRecording, page_screen: Any
) -> None:
    """Every state shown (50 Hz): the path and the mode of a tick appear and go with the fleet
    state that tick stepped to, never one state early."""
    screen = page_screen
    play_fleet(
        demo, screen, ScaledClock(1000.0, SimClock()), publish_hz=Config().swarm.control_rate_hz
    )
    assert len(screen.snapshots) == len(demo.of(TOPIC_FLEET))
    phases = [s["phase"] for s in screen.snapshots]
    modes = [s["mode"] for s in screen.snapshots]
    following = [i for i, p in enumerate(phases) if p == "following_path"]
    assert following == list(range(following[0], following[-1] + 1))
    assert modes.index("fly_path") == following[0]
    assert all(screen.snapshots[i]["path"]["processed_m"] for i in following)
    assert not screen.snapshots[following[-1] + 1]["path"]["processed_m"]


def test_the_cli_replays_on_the_operator_screen_and_plays_the_fleet_back(
    demo_mcap: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    screen = ["--speed", "1000", "--no-browser", "--port", "0"]
    assert main(["replay", str(demo_mcap), *screen]) == 0
    out = capsys.readouterr().out
    assert "commands: 11 recorded, 11 re-run: the same" in out
    assert main(["replay", str(demo_mcap), "--fleet-only", *screen]) == 0
    recording = read_session(demo_mcap)
    shown = round(recording.end_s * 20) + 1  # the screen's 20 Hz
    total = len(recording.of(TOPIC_FLEET))
    assert f"played {shown} of {total} fleet states (20 a second at most) at 1000 x" in (
        capsys.readouterr().out
    )


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    cut=st.floats(0.0, 1.0),
    flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), max_size=3),
)
def test_a_cut_or_damaged_file_reads_as_far_as_it_is_whole_or_is_one_error(
    demo_mcap: Path, tmp_path: Path, cut: float, flips: list[tuple[float, int]]
) -> None:
    data = bytearray(demo_mcap.read_bytes()[: int(demo_mcap.stat().st_size * cut)])
    for where, xor in flips:
        if data:
            data[min(int(where * len(data)), len(data) - 1)] ^= xor
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(data))
    problem: InputDataError | None = None
    try:
        recording = read_session(path)
    except InputDataError as exc:
        problem = exc
    if problem is not None:  # one line naming the file
        assert str(problem).startswith(str(path))
        assert "\n" not in str(problem)
        return
    assert recording.bytes_read <= len(data)
    assert recording.truncated or (not flips and cut == 1.0) or recording.bytes_read == len(data)
    assert recording.counts.get(TOPIC_FLEET, 0) <= 3200


@given(
    positions=arrays(np.float64, (4, 3), elements=st.floats(-50, 50)),
    velocities=arrays(np.float64, (4, 3), elements=st.floats(-5, 5)),
    separation=st.one_of(st.floats(0.0, 100.0), st.just(math.inf)),
)
def test_fleet_state_round_trips_to_micrometres(
    positions: np.ndarray, velocities: np.ndarray, separation: float
) -> None:
    state = FleetState(
        time_s=1.25,
        phase=FleetPhase.FORMATION,
        positions_m=positions,
        velocities_mps=velocities,
        goals_m=positions[::-1].copy(),
        airborne=np.array([True, False, True, True]),
        min_separation_m=separation,
        path=None,
        path_progress=0.5,
    )
    spec = CHANNELS[TOPIC_FLEET]
    back = spec.loads(spec.dumps(state))
    np.testing.assert_allclose(back.positions_m, positions, atol=5e-7, rtol=0)
    np.testing.assert_allclose(back.velocities_mps, velocities, atol=5e-7, rtol=0)
    np.testing.assert_array_equal(back.airborne, state.airborne)
    assert (
        back.min_separation_m == pytest.approx(separation)
        if math.isfinite(separation)
        else math.isinf(back.min_separation_m)
    )
    assert back.phase == FleetPhase.FORMATION


def test_the_announced_message_count_is_the_count_a_reader_finds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "s.mcap"
    assert main(["demo", "--headless", "--out", str(tmp_path / "o"), "--record", str(path)]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("recorded "))
    counts = read_session(path).counts
    views = counts[TOPIC_SCENE] + counts[TOPIC_LOG]
    assert line == (
        f"recorded {sum(counts.values())} messages to {path} "
        f"({sum(counts.values()) - views} of SwarmPaint's channels, {views} Foxglove views)"
    )


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["replay", "--convert", "{demo}", "--out", "{tmp}/hands.jsonl"], "--out"),
        (["record", "--out", "{tmp}/swarm.json"], "--out"),
        (["demo", "--headless", "--out", "{tmp}/r", "--record", "{tmp}/s.json"], "--record"),
    ],
)
def test_a_recording_not_named_mcap_is_refused_under_the_flag_given(
    argv: list[str], flag: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [a.format(demo=bundled_demo_path(), tmp=tmp_path) for a in argv]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert f"error: {flag} {tmp_path}/" in err
    assert "a session recording is an MCAP file: name it .mcap" in err


def test_a_session_that_recorded_no_command_is_compared_all_the_same(
    demo: SessionRecording,
) -> None:
    """A real session with no command must not pass as a landmark file (nothing to compare):
    its re-run's commands are a difference."""
    recording = dataclasses.replace(demo, messages={**demo.messages, TOPIC_COMMANDS: []})
    comparison = compare(recording, rerun(demo, replay_config(demo), SimClock()))
    assert comparison.comparable
    assert not comparison.commands_match
    assert "DIFFERENT" in comparison.lines()[0]


def test_a_landmark_file_without_frames_is_neither_re_run_nor_converted(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = tmp_path / "empty.jsonl"
    empty.write_text('{"format": "swarmpaint-landmarks", "version": 1, "meta": {}}\n')
    assert main(["replay", str(empty), "--headless", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "holds no hand frames to re-run" in err
    assert "--fleet-only" not in err
    assert main(["replay", "--convert", str(empty), "--out", str(tmp_path / "e.mcap")]) == 2
    assert "holds no hand frames: nothing to convert" in capsys.readouterr().err
    assert not (tmp_path / "e.mcap").exists()


def test_a_run_stopped_before_its_first_tick_leaves_an_earlier_recording_as_it_was(
    tmp_path: Path,
) -> None:
    """It replaced a good recording of that name with an empty one."""
    from swarmpaint.app.recordings.recorder import recording_listeners

    path = tmp_path / "session.mcap"
    path.write_bytes(b"an earlier recording")
    said: list[str] = []
    with recording_listeners(Config(), path, None, {}, said.append) as listeners:
        assert len(listeners) == 1
    assert path.read_bytes() == b"an earlier recording"
    assert not path.with_name("session.mcap.partial").exists()
    assert said == [
        f"nothing was recorded: the run stopped before its first tick; {path} is as it was"
    ]


FILE_LIMIT = """
import resource, signal, sys
from swarmpaint.app.cli import main
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG
resource.setrlimit(resource.RLIMIT_FSIZE, (400_000, 400_000))
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.slow
def test_a_recording_whose_writes_fail_says_why_in_one_line_and_keeps_what_it_wrote(
    tmp_path: Path,
) -> None:
    """A full disk gave a warning with a Rust error dump for every message, an error line that
    did not name the cause, and deleted the partial file that would have replayed."""
    import subprocess
    import sys

    path = tmp_path / "session.mcap"
    path.write_bytes(b"an earlier recording")
    argv = ["demo", "--headless", "--out", str(tmp_path / "out"), "--record", str(path)]
    done = subprocess.run([sys.executable, "-c", FILE_LIMIT, *argv], capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert done.returncode == 2
    assert "foxglove" not in done.stderr
    error = done.stderr.strip().splitlines()[-1]
    assert error.startswith(
        f"swarmpaint demo: error: cannot write recording {path} (File too large)"
    )
    assert f"kept in {path}.partial" in error
    assert path.read_bytes() == b"an earlier recording"
    cut = read_session(path.with_name("session.mcap.partial"))
    assert cut.truncated
    assert len(cut.of(TOPIC_FLEET)) > 100
