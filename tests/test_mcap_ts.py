"""The file as Foxglove's own TypeScript MCAP reader sees it (@mcap/core, protobufjs).

Slow, and it needs node/npm and the npm registry: the packages are installed once into
``$PUMA_ISMC_NPM_CACHE`` (default: a folder under the system temp dir).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from puma_ismc import logs
from puma_ismc.config import EpisodeConfig
from puma_ismc.episode import run_episode

pytestmark = pytest.mark.slow

SCRIPT = r"""
const fs = require("fs");
const { McapIndexedReader } = require("@mcap/core");
const { loadDecompressHandlers, protobufFromBinaryDescriptor } = require("@mcap/support");
(async () => {
  const buf = fs.readFileSync(process.argv[2]);
  const readable = { size: async () => BigInt(buf.length),
    read: async (off, len) => buf.subarray(Number(off), Number(off + len)) };
  const reader = await McapIndexedReader.Initialize({ readable,
    decompressHandlers: await loadDecompressHandlers() });
  const out = { channels: {}, counts: {}, schemas: reader.schemasById.size };
  for (const ch of reader.channelsById.values()) {
    const s = reader.schemasById.get(ch.schemaId);
    out.channels[ch.topic] = { encoding: ch.messageEncoding, schema: s.name, enc: s.encoding };
  }
  for (const [id, n] of reader.statistics.channelMessageCounts)
    out.counts[reader.channelsById.get(id).topic] = Number(n);
  const ch = [...reader.channelsById.values()].find((c) => c.topic === "/control");
  const s = reader.schemasById.get(ch.schemaId);
  const T = protobufFromBinaryDescriptor(s.data).lookupType(s.name);
  for await (const m of reader.readMessages({ topics: ["/control"] })) {
    out.first = T.toObject(T.decode(m.data), { defaults: true });
    break;
  }
  console.log(JSON.stringify(out));
})().catch((e) => { console.error(e); process.exit(1); });
"""


@pytest.fixture(scope="module")
def node_modules():
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node/npm not installed: the TypeScript reader check needs them")
    cache = Path(os.environ.get("PUMA_ISMC_NPM_CACHE", Path(tempfile.gettempdir()) / "puma_npm"))
    if not (cache / "node_modules" / "@mcap" / "support").exists():
        cmd = [
            "npm",
            "install",
            "--prefix",
            str(cache),
            "@mcap/core",
            "@mcap/support",
            "protobufjs",
        ]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        if r.returncode != 0:
            pytest.skip(f"npm install failed (no registry?): {r.stderr[-300:]}")
    return cache


def test_typescript_reader_reads_the_file(node_modules, tmp_path):
    rec = run_episode(EpisodeConfig(duration=0.3, seed=5))
    p = logs.write_mcap(rec, tmp_path / "ep.mcap")
    js = tmp_path / "read.js"
    js.write_text(SCRIPT)
    env = {**os.environ, "NODE_PATH": str(node_modules / "node_modules")}
    r = subprocess.run(["node", str(js), str(p)], capture_output=True, text=True, env=env,
                       timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert set(out["channels"]) == set(logs.TOPICS)
    assert out["channels"]["/control"] == {
        "encoding": "protobuf", "schema": "puma_ismc.Control", "enc": "protobuf",
    }  # fmt: skip
    assert out["channels"]["/robot_description"]["schema"] == "std_msgs/String"
    n = len(rec.t)
    assert out["counts"]["/control"] == n
    assert out["counts"]["/tf"] == out["counts"]["/joint_states"] == len(range(0, n, 10))
    first = out["first"]
    assert (
        first["e"] == rec.e[0].tolist()
        and first["signals"]["tau0"] == rec.signals["tau0"][0].tolist()
    )
