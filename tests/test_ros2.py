"""The ROS 2 bag: the standard message types, decoded with the ROS 2 decoder."""

from __future__ import annotations

import json

import numpy as np
import pytest

from puma_ismc import logs
from puma_ismc.config import EpisodeConfig
from puma_ismc.episode import run_episode

pytest.importorskip("mcap_ros2")


def test_ros2_bag_decodes_with_the_ros2_decoder(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    rec = run_episode(EpisodeConfig(duration=0.2, seed=2))
    p = logs.write_mcap(rec, tmp_path / "ep.mcap", fmt="ros2")
    with open(p, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        got: dict[str, list] = {}
        for schema, channel, message, msg in reader.iter_decoded_messages():
            assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
            got.setdefault(channel.topic, []).append((schema.name, message.log_time, msg))
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    assert {c.topic for c in summary.channels.values()} == {
        "/joint_states", "/tf", "/tf_static", "/robot_description", "/clock",
    }  # fmt: skip
    n = len(rec.t)
    js = got["/joint_states"]
    assert len(js) == n and js[0][0] == "sensor_msgs/msg/JointState"
    assert list(js[5][2].name) == ["j1", "j2", "j3"]
    assert np.array_equal([list(m.position) for _, _, m in js], rec.q)
    assert np.array_equal([list(m.effort) for _, _, m in js], rec.tau)
    assert [t for _, t, _ in js] == np.rint(rec.t * 1e9).astype(np.int64).tolist()
    [(name, _, static)] = got["/tf_static"]
    assert name == "tf2_msgs/msg/TFMessage"
    pairs = [(tr.header.frame_id, tr.child_frame_id) for tr in static.transforms]
    assert ("world", "base") in pairs
    moving = [(tr.header.frame_id, tr.child_frame_id) for tr in got["/tf"][0][2].transforms]
    assert moving == [("base", "link1"), ("link1", "link2"), ("link2", "link3")]
    assert len(got["/tf"]) == len(range(0, n, 10))
    [(name, _, desc)] = got["/robot_description"]
    assert name == "std_msgs/msg/String" and "<robot" in desc.data
    clock = got["/clock"]
    assert clock[0][0] == "rosgraph_msgs/msg/Clock" and clock[-1][2].clock.nanosec == round(
        rec.t[-1] * 1e9
    )
    assert json.loads(meta["puma_ismc.episode"]["config"])["seed"] == 2
