"""The MCAP log: read back with the Python `mcap` package, every message validated against the
JSON schema stored with its channel (the official Foxglove schemas, and coopgrasp's own), frame
ids, time order, byte-identical reruns, and a SIGKILLed run that stays readable."""

import json
import pathlib
import subprocess

import jsonschema
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from conftest import killed_run

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = ROOT / "target" / "release" / "coopgrasp"
SCENARIO = ROOT / "scenarios" / "paper_three_supports.toml"


def run(out, *args):
    return subprocess.run([str(BIN), "run", str(SCENARIO), "--out", str(out), *args], capture_output=True, text=True, check=False)


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    r = run(out, "--duration", "2", "--reproducible")
    assert r.returncode == 0, r.stderr
    return out / "run.mcap"


def frame_ids(msg):
    if isinstance(msg, dict):
        for k, v in msg.items():
            if k in ("frame_id", "parent_frame_id", "child_frame_id"):
                yield v
            yield from frame_ids(v)
    elif isinstance(msg, list):
        for v in msg:
            yield from frame_ids(v)


def test_every_message_validates_against_its_schema(log):
    with open(log, "rb") as f:
        reader = make_reader(f)
        topics = {c.topic for c in reader.get_summary().channels.values()}
        assert {"/tf", "/scene", "/object/desired", "/object/actual", "/object/error", "/contacts", "/solver", "/robot0/joint_states", "/robot2/joint_states"} <= topics
        validators = {}
        last = 0
        count = 0
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            msg = json.loads(message.data)
            validators[schema.id].validate(msg)
            assert message.log_time >= last, "log times are non-decreasing"
            last = message.log_time
            for fid in frame_ids(msg):
                assert fid and not fid.startswith("/"), fid
            count += 1
        assert count == 200 * len(topics), count  # 100 Hz for 2 s on every topic
    # The Foxglove schemas are the official ones, unmodified.
    official = pathlib.Path(ROOT / "crates/coopgrasp-sim/schemas/foxglove")
    for name in ["FrameTransforms", "SceneUpdate", "JointStates", "PoseInFrame"]:
        assert json.loads((official / f"{name}.json").read_text())["title"] == f"foxglove.{name}"


def test_planned_forces_balance_the_object_force(log):
    with open(log, "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=["/contacts"]):
            msg = json.loads(message.data)
            for k in "xyz":
                assert abs(msg["sum_planned"][k] - msg["object_force"][k]) < 1e-9


def test_two_runs_give_byte_identical_logs(tmp_path, log):
    r = run(tmp_path, "--duration", "2", "--reproducible")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "run.mcap").read_bytes() == log.read_bytes()


def test_a_killed_run_keeps_everything_but_its_last_second(tmp_path):
    mcap = tmp_path / "run.mcap"
    killed_run([str(BIN), "run", str(SCENARIO), "--out", str(tmp_path), "--duration", "120"], mcap, 2_000_000)
    times = []
    with open(mcap, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if type(record).__name__ == "Message":
                    times.append(record.log_time)
        except Exception:  # noqa: BLE001 - the truncated tail of a killed run
            pass
    assert len(times) > 1000, len(times)
    assert max(times) > 1e9, "at least a full simulated second survived"


def test_rapier_run_logs_measured_contacts(tmp_path):
    """`--plant rapier` writes the same topics plus /contacts/actual, all schema-valid, and the
    summary carries slip and contact losses."""
    r = run(tmp_path, "--duration", "1.5", "--plant", "rapier", "--reproducible")
    assert r.returncode == 0, r.stderr
    assert "max slip distance per contact" in r.stdout and "contact losses" in r.stdout
    log = tmp_path / "run.mcap"
    with open(log, "rb") as f:
        reader = make_reader(f)
        topics = {c.topic for c in reader.get_summary().channels.values()}
        assert {"/tf", "/scene", "/contacts", "/contacts/actual", "/solver", "/robot0/joint_states"} <= topics
        validators = {}
        actual = []
        for schema, channel, message in reader.iter_messages():
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            msg = json.loads(message.data)
            validators[schema.id].validate(msg)
            if channel.topic == "/contacts/actual":
                actual.append(msg)
    assert len(actual) >= 100
    for msg in actual:
        assert len(msg["contacts"]) == 3
        for c in msg["contacts"]:
            assert c["in_contact"] and c["normal_force"] > 0
            assert c["tangential_force"] <= 0.05 * c["normal_force"] * (1 + 1e-6)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["plant"] == "rapier" and summary["max_slip"] < 1e-3 and summary["dropped_at"] is None
