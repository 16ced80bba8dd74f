"""The Foxglove SDK sink: protobuf MCAP read back with the official readers, the frame chain of the 3D panel,
every field of the state against the env, a live WebSocket client on loopback, and a full disk."""

from __future__ import annotations

import base64
import json
import socket
import struct
import subprocess
import threading
import time
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import quadgym
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from quadgym.logs import read_mcap, read_mcap_metadata, read_rrd
from quadgym.wrappers import RecordEpisode

websockets_sync = pytest.importorskip("websockets.sync.client")

SCHEMAS = {"/tf": "foxglove.FrameTransform", "/scene": "foxglove.SceneUpdate", "/quadgym/state": "quadgym.State"}
# The env's state vector (x, y, z, θ, φ, ψ, ẋ, ẏ, ż, θ̇, φ̇, ψ̇) and the state message's fields for it.
STATE_FIELDS = ("x", "y", "z", "theta", "phi", "psi", "vx", "vy", "vz", "theta_rate", "phi_rate", "psi_rate")
REWARDS = ("tracking", "effort", "smoothness", "alive", "crash")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_every_channel_decodes_with_the_official_readers(paper_run) -> None:  # type: ignore[no-untyped-def]
    root, _ = paper_run
    path = root / "runs" / "paper" / "paper.mcap"
    last: dict[str, int] = {}
    counts: dict[str, int] = {}
    frames: set[tuple[str, str]] = set()
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            assert schema is not None and schema.name == SCHEMAS[channel.topic]
            assert schema.encoding == "protobuf" and channel.message_encoding == "protobuf"
            assert message.log_time >= last.get(channel.topic, 0), f"{channel.topic} goes back in time"
            last[channel.topic] = message.log_time
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/tf":
                frames.add((decoded.parent_frame_id, decoded.child_frame_id))
            elif channel.topic == "/scene":
                assert decoded.entities[0].frame_id == "body" and decoded.entities[0].id == "quadrotor"
    # The 3D panel follows `body`, which must hang off `world`; the reference is a sibling frame.
    assert frames == {("world", "body"), ("world", "reference")}
    steps = 12 * 6000
    assert counts == {"/tf": 2 * steps, "/scene": steps, "/quadgym/state": steps}


def test_read_mcap_returns_every_field_as_the_env_had_it(tmp_path) -> None:  # type: ignore[no-untyped-def]
    env = RecordEpisode(gym.make("quadgym/Track-v0", action_mode="residual"), mcap=tmp_path / "e.mcap")
    env.reset(seed=3)
    base = env.unwrapped
    inner = base._internal
    states = [base.state.copy()]
    references = [inner.reference.copy()]
    inputs, winds, times, terms = [np.zeros(4)], [np.zeros(3)], [0.0], [dict.fromkeys(REWARDS, 0.0)]
    for _ in range(60):
        _, _, _, _, info = env.step(base.expert_action("af-pd-smc"))
        states.append(base.state.copy())
        references.append(inner.reference.copy())
        inputs.append(inner.last_input.copy())
        winds.append(inner.wind_force.copy())
        times.append(inner.time_secs)
        terms.append(info["reward_terms"])
    env.close()
    data = read_mcap(tmp_path / "e.mcap")
    state = data["/quadgym/state"]
    assert state["episode"].dtype.kind in "iu" and state["step"].dtype.kind in "iu", "integer fields stay integers"
    assert np.array_equal(state["step"], np.arange(61))
    # Doubles on the wire: the encoding's precision is the simulation's, so every comparison is exact.
    np.testing.assert_array_equal(np.column_stack([state[f] for f in STATE_FIELDS]), np.array(states))
    ref = np.array(references)
    np.testing.assert_array_equal(np.column_stack([state[f] for f in ("x_ref", "y_ref", "z_ref")]), ref[:, :3])
    np.testing.assert_array_equal(state["psi_d"], ref[:, 9])
    for k, axis in enumerate("xyz"):
        np.testing.assert_array_equal(state[f"e_{axis}"], ref[:, k] - np.array(states)[:, k])
    # The reset row has no input, wind or reward yet; every stepped row has the env's own.
    np.testing.assert_array_equal(np.column_stack([state[f"u{k}"] for k in range(3, 7)])[1:], np.array(inputs)[1:])
    np.testing.assert_array_equal(np.column_stack([state[f"wind_{a}"] for a in "xyz"])[1:], np.array(winds)[1:])
    np.testing.assert_array_equal(state["sim_time"], np.array(times))
    for name in REWARDS:
        np.testing.assert_array_equal(state[f"reward_{name}"][1:], [t[name] for t in terms[1:]])
    # The expert's internals: the residual mode's AF-PD-SMC gains and surfaces are logged (and not constant).
    assert np.all(state["kp_z"][1:] > 0) and np.ptp(state["s_z"][1:]) > 0
    tf = data["/tf"]
    body = tf["child_frame_id"] == "body"
    np.testing.assert_array_equal(tf["translation.x"][body], np.array(states)[:, 0])
    np.testing.assert_array_equal(tf["translation.x"][~body], ref[:, 0])
    assert set(tf["parent_frame_id"]) == {"world"}


def test_make_vec_serves_the_recorded_env_live_beside_the_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "vec.mcap"
    envs = gym.make_vec(
        "quadgym/Track-v0", num_envs=3, max_episode_steps=30, record={"mcap": path, "foxglove_ws": "127.0.0.1:0"}
    )
    envs.reset(seed=0)
    for _ in range(40):
        envs.step(np.zeros((3, 4), dtype=np.float32))
    envs.close()
    state = read_mcap(path)["/quadgym/state"]
    # Env 0 streamed: its reset row and 30 steps, then the reset step (NEXT_STEP) and 9 more steps.
    assert list(np.unique(state["episode"], return_counts=True)[1]) == [31, 10]


def _subscribe_and_collect(port: int, topics: set[str], stop: threading.Event, out: dict[str, Any]) -> None:
    """A Foxglove WebSocket client: subscribes to `topics`, decodes every message, until `stop` or 30 s."""
    decoders: dict[int, tuple[str, Any]] = {}
    with websockets_sync.connect(
        f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=10, max_size=None
    ) as ws:
        out["subprotocol"] = ws.subprotocol
        deadline = time.monotonic() + 30
        while not stop.is_set() and time.monotonic() < deadline:
            try:
                frame = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    subs = []
                    for ch in msg["channels"]:
                        if ch["topic"] in topics:
                            sub_id = len(decoders) + 1
                            schema = Schema(
                                id=1,
                                name=ch["schemaName"],
                                encoding=ch["schemaEncoding"],
                                data=base64.b64decode(ch["schema"]),
                            )
                            decoder = DecoderFactory().decoder_for(ch["encoding"], schema)
                            decoders[sub_id] = (ch["topic"], decoder)
                            out.setdefault("schemas", {})[ch["topic"]] = ch["schemaName"]
                            subs.append({"id": sub_id, "channelId": ch["id"]})
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    out["subscribed"] = True
                continue
            assert frame[0] == 0x01, "message data"
            sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
            topic, decoder = decoders[sub_id]
            out.setdefault(topic, []).append(decoder(frame[13:]))
            if "disconnect_after" in out and len(out.get("/quadgym/state", [])) >= out["disconnect_after"]:
                return


def test_a_live_client_on_loopback_receives_and_decodes_the_channels(tmp_path) -> None:  # type: ignore[no-untyped-def]
    port = _free_port()
    env = RecordEpisode(gym.make("quadgym/Hover-v0"), mcap=tmp_path / "live.mcap", foxglove_ws=f"127.0.0.1:{port}")
    env.reset(seed=0)
    got: dict[str, Any] = {"disconnect_after": 50}
    stop = threading.Event()
    client = threading.Thread(target=_subscribe_and_collect, args=(port, {"/tf", "/quadgym/state"}, stop, got))
    client.start()
    deadline = time.monotonic() + 15
    while not got.get("subscribed") and time.monotonic() < deadline:
        time.sleep(0.02)
    assert got.get("subscribed"), "the client saw the channels advertised"
    time.sleep(0.3)  # the server registers the subscription
    steps = 0
    # Step until the client has its 50 states and hangs up mid-episode, then go on without it.
    base = env.unwrapped
    # Hover-v0: 1,000 steps of 10 ms; the client leaves after 50 states, the episode goes on to 900 steps.
    while client.is_alive() and steps < 800:
        env.step(base.expert_action("pid"))
        steps += 1
        time.sleep(0.002)
    stop.set()
    client.join(timeout=10)
    while steps < 900:
        env.step(base.expert_action("pid"))
        steps += 1
    env.close()
    assert got["subprotocol"] == "foxglove.sdk.v1"
    assert got["schemas"] == {"/tf": "foxglove.FrameTransform", "/quadgym/state": "quadgym.State"}
    live_states = got["/quadgym/state"]
    assert len(live_states) >= 50 and "/scene" not in got, "only the subscribed channels arrive"
    assert {m.child_frame_id for m in got["/tf"]} == {"body", "reference"}
    assert len(live_states) < steps, "the client left mid-episode"
    # The file lost nothing to the client that came and went: one state per step (100 Hz control, 100 Hz
    # logging) plus the reset state.
    state = read_mcap(tmp_path / "live.mcap")["/quadgym/state"]
    assert np.array_equal(state["step"], np.arange(steps + 1))
    by_step = {int(s): float(z) for s, z in zip(state["step"], state["z"], strict=True)}
    for m in live_states:
        assert by_step[m.step] == m.z, "the live message is the file's"


def test_the_renamed_protocol_is_the_one_the_sdk_speaks(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # Foxglove renamed `foxglove.websocket.v1` to `foxglove.sdk.v1`; the SDK 0.30.3 server refuses the old name.
    port = _free_port()
    env = RecordEpisode(gym.make("quadgym/Hover-v0"), foxglove_ws=f"127.0.0.1:{port}")
    with pytest.raises(Exception, match="400"):
        websockets_sync.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.websocket.v1"], open_timeout=5)
    env.close()


def test_a_full_disk_warns_once_and_the_other_sink_goes_on(tmp_path) -> None:  # type: ignore[no-untyped-def]
    env = RecordEpisode(gym.make("quadgym/Track-v0"), mcap="/dev/full", rrd=tmp_path / "ok.rrd")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for seed in range(3):
            env.reset(seed=seed)
            for _ in range(40):
                _, _, terminated, truncated, _ = env.step(np.zeros(4))
                assert not (terminated or truncated), "the simulation goes on"
        env.close()
    recording = [w for w in caught if issubclass(w.category, quadgym.errors.RecordingWarning)]
    assert len(recording) == 1 and "/dev/full" in str(recording[0].message)
    assert len(read_rrd(tmp_path / "ok.rrd")) == 3, "the rrd has every episode"


def test_make_vec_on_a_full_disk_warns_once(tmp_path) -> None:  # type: ignore[no-untyped-def]
    envs = gym.make_vec("quadgym/Track-v0", num_envs=2, max_episode_steps=20, record={"mcap": "/dev/full"})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        envs.reset(seed=0)
        for _ in range(70):
            envs.step(np.zeros((2, 4)))
        envs.close()
    assert sum(issubclass(w.category, quadgym.errors.RecordingWarning) for w in caught) == 1


def test_a_bad_live_address_is_a_config_error_naming_it() -> None:
    with pytest.raises(quadgym.ConfigError, match="foxglove_ws=localhost"):
        RecordEpisode(gym.make("quadgym/Hover-v0"), foxglove_ws="localhost")
    with pytest.raises(quadgym.ConfigError, match="foxglove_ws=8765"):
        RecordEpisode(gym.make("quadgym/Hover-v0"), foxglove_ws=8765)  # type: ignore[arg-type]
    with pytest.raises(quadgym.ConfigError, match="foxglove_ws"):
        gym.make_vec("quadgym/Hover-v0", num_envs=2, record={"foxglove_ws": "127.0.0.1:99999"})


def test_the_metadata_and_attachments_survive_the_move_to_the_sdk(tmp_path) -> None:  # type: ignore[no-untyped-def]
    env = RecordEpisode(gym.make("quadgym/Hover-v0"), mcap=tmp_path / "m.mcap", label="pid")
    env.reset(seed=4)
    env.step(np.zeros(4))
    env.close()
    ((name, meta),) = read_mcap_metadata(tmp_path / "m.mcap")
    assert name == "episode-0" and meta["seed"] != "" and meta["controller"] == "pid"
    with (tmp_path / "m.mcap").open("rb") as fh:
        reader = make_reader(fh)
        (attachment,) = list(reader.iter_attachments())
    assert attachment.name == "episode-0/scenario.toml" and b"[params]" in attachment.data


def test_read_mcap_still_reads_the_json_files_of_earlier_versions(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from mcap.writer import Writer

    path = tmp_path / "old.mcap"
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start()
        schema = w.register_schema(name="quadgym.State", encoding="jsonschema", data=b"{}")
        channel = w.register_channel(topic="/quadgym/state", message_encoding="json", schema_id=schema)
        for step in range(3):
            msg = json.dumps({"episode": 0.0, "step": float(step), "x": 0.5 * step}).encode()
            w.add_message(channel_id=channel, log_time=step, data=msg, publish_time=step)
        w.finish()
    state = read_mcap(path)["/quadgym/state"]
    np.testing.assert_array_equal(state["x"], [0.0, 0.5, 1.0])
    assert list(state["schema"]) == ["quadgym.State"] * 3


def test_the_benchmark_on_a_full_disk_prints_one_error_and_keeps_every_rrd_episode(binaries, tmp_path) -> None:  # type: ignore[no-untyped-def]
    # The failing file must not cost the other sink any episode, including the one being written when it failed.
    done = subprocess.run(
        [
            binaries["bench"],
            "--no-plots",
            "--out",
            str(tmp_path),
            "--mcap",
            "/dev/full",
            "--rrd",
            str(tmp_path / "ok.rrd"),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("quadgym-bench: error:")]
    assert len(errors) == 1 and "/dev/full" in errors[0]
    assert "recorded 8 episodes into" in done.stderr
    assert len(read_rrd(tmp_path / "ok.rrd")) == 8
