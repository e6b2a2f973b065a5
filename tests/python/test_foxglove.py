"""The shipped Foxglove layout (`foxglove/coopgrasp-layout.json`) and the logs it is for.

- Every MCAP log the project writes (one writer: `coopgrasp run` and `coopgrasp.run(mcap=...)`)
  passes the third-party checker `pymcap-cli doctor` with no warning or error — each shipped
  scenario on both plants; a SIGKILLed run's log is still read by it (its errors are the missing
  footer and the cut chunk, nothing else).
- The layout has the structure of a layout exported by Foxglove (top-level keys, panel ids
  `Type!id`, a Tab panel holding mosaic trees of `first`/`second`/`direction`/
  `splitPercentage`), and every key of every panel's config is one Foxglove's own layout
  types (the `foxglove.layouts` module of the PyPI package foxglove-sdk) know for that panel.
- It names only topics every shipped scenario's log contains, and each of its message paths
  resolves to a number (or, for the solver status, a string) in the logs of at least one.
"""

import dataclasses
import json
import pathlib
import re
import subprocess
import sys

import foxglove.layouts as fl
import pytest
from conftest import killed_run
from mcap.reader import make_reader

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = ROOT / "target" / "release" / "coopgrasp"
LAYOUT = ROOT / "foxglove" / "coopgrasp-layout.json"
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
DOCTOR = pathlib.Path(sys.executable).parent / "pymcap-cli"


def doctor(path):
    """pymcap-cli doctor's findings and summary for `path` (its JSON-lines output)."""
    r = subprocess.run([str(DOCTOR), "doctor", str(path), "--format", "jsonl"], capture_output=True, text=True, check=False)
    lines = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    findings = [x for x in lines if x["type"] == "finding"]
    summary = [x for x in lines if x["type"] == "summary"]
    assert len(summary) == 1, (r.returncode, r.stdout, r.stderr)
    return findings, summary[0]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """The log of every shipped scenario on both plants (0.5 s each)."""
    out = {}
    for scenario in SCENARIOS:
        for plant in ["model", "rapier"]:
            d = tmp_path_factory.mktemp(f"{scenario.stem}-{plant}")
            r = subprocess.run([str(BIN), "run", str(scenario), "--plant", plant, "--duration", "0.5", "--out", str(d)], capture_output=True, text=True, check=False)
            # The literal paper scenario fails physically at t = 0 (exit 1) and still logs.
            assert r.returncode in (0, 1), (scenario, plant, r.stderr)
            assert "warning" not in r.stderr, r.stderr
            out[(scenario.stem, plant)] = d / "run.mcap"
    return out


def test_shipped_scenarios_are_the_expected_ones():
    assert {s.stem for s in SCENARIOS} >= {"paper_three_supports", "paper_two_robots", "paper_literal", "dual_ur5_box", "dual_panda_tray"}


def test_every_log_passes_pymcap_cli_doctor(logs):
    for key, path in logs.items():
        findings, summary = doctor(path)
        bad = [f for f in findings if f["severity"] in ("error", "warning")]
        assert not bad, (key, bad)
        assert summary["errors"] == 0 and summary["warnings"] == 0 and summary["messages"] > 0, (key, summary)


def test_doctor_reads_a_killed_runs_log(tmp_path):
    mcap = tmp_path / "run.mcap"
    killed_run([str(BIN), "run", str(ROOT / "scenarios" / "dual_ur5_box.toml"), "--plant", "rapier", "--duration", "60", "--out", str(tmp_path)], mcap, 3_000_000)
    findings, summary = doctor(mcap)
    errors = {f["code"] for f in findings if f["severity"] == "error"}
    # What a cut file lacks, and nothing else.
    assert errors <= {"BAD_TRAILING_MAGIC", "TRUNCATED_RECORD_BODY", "MISSING_FOOTER", "MISSING_DATA_END", "TRUNCATED_RECORD_HEADER"}, findings
    assert not [f for f in findings if f["severity"] == "warning"], findings
    assert summary["messages"] > 1000 and summary["chunks"] > 1, summary


# --- the layout's structure ------------------------------------------------------------------

# The top-level keys of a layout exported by Foxglove's app (Layouts → Export, 2025).
EXPORTED_KEYS = {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}


def keys_of(cls):
    """The JSON keys foxglove-sdk's layout type `cls` writes (all fields set, so none dropped)."""
    obj = cls.__new__(cls)
    for f in dataclasses.fields(cls):
        setattr(obj, f.name, 0)
    return set(obj._to_dict().keys())


def literal_values(cls, field):
    hint = {f.name: f for f in dataclasses.fields(cls)}[field].type
    return set(re.findall(r"['\"]([^'\"]+)['\"]", str(hint)))


def leaves(tree):
    if isinstance(tree, str):
        yield tree
        return
    assert set(tree) == {"first", "second", "direction", "splitPercentage"}, tree
    assert tree["direction"] in ("row", "column") and 0 < tree["splitPercentage"] < 100, tree
    yield from leaves(tree["first"])
    yield from leaves(tree["second"])


@pytest.fixture(scope="module")
def layout():
    return json.loads(LAYOUT.read_text())


def test_layout_has_the_exported_structure(layout):
    assert set(layout) == EXPORTED_KEYS
    configs = layout["configById"]
    for panel_id in configs:
        assert re.fullmatch(r"[A-Za-z0-9]+![A-Za-z0-9_]+", panel_id), panel_id
    root = layout["layout"]
    assert root.startswith("Tab!")
    tabs = configs[root]
    assert set(tabs) == {"activeTabIdx", "tabs"} and 0 <= tabs["activeTabIdx"] < len(tabs["tabs"])
    used = [root]
    for tab in tabs["tabs"]:
        assert set(tab) == {"title", "layout"}
        used += list(leaves(tab["layout"]))
    assert sorted(used) == sorted(configs), "every panel placed exactly once"


def test_panel_configs_use_only_keys_foxglove_knows(layout):
    panel_title = {"foxglovePanelTitle"}  # what an exported layout stores a panel's title in
    config_types = {"3D": fl.ThreeDeeConfig, "Plot": fl.PlotConfig, "StateTransitions": fl.StateTransitionsConfig, "RawMessages": fl.RawMessagesConfig}
    for panel_id, config in layout["configById"].items():
        kind = panel_id.split("!")[0]
        if kind == "Tab":
            continue
        assert kind in config_types, panel_id
        assert set(config) <= keys_of(config_types[kind]) | panel_title, (panel_id, set(config) - keys_of(config_types[kind]))
        if kind == "Plot":
            for series in config["paths"]:
                assert set(series) <= keys_of(fl.PlotSeries), series
                assert series["timestampMethod"] in literal_values(fl.PlotSeries, "timestamp_method"), series
        if kind == "StateTransitions":
            for series in config["paths"]:
                assert set(series) <= keys_of(fl.StateTransitionsSeries), series
        if kind == "3D":
            assert set(config["cameraState"]) <= keys_of(fl.ThreeDeeCameraState)
            assert set(config["scene"]) <= keys_of(fl.BaseRendererSceneSettings)
            assert set(config["scene"]["transforms"]) <= keys_of(fl.BaseRendererTransforms)
            assert set(config["publish"]) <= keys_of(fl.ThreeDeePublishSettings)
            for layer in config["layers"].values():
                assert layer["layerId"] == "foxglove.Grid" and set(layer) <= keys_of(fl.BaseRendererGridLayerSettings), layer
            assert config["followMode"] in literal_values(fl.ThreeDeeConfig, "follow_mode"), config["followMode"]


# --- the layout against the logs -------------------------------------------------------------


def messages_by_topic(path):
    """One decoded message per topic (the last one) and the /tf child frames."""
    last, frames = {}, set()
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            msg = json.loads(message.data)
            last[channel.topic] = msg
            if channel.topic == "/tf":
                frames |= {t["child_frame_id"] for t in msg["transforms"]}
    return last, frames


def resolve(path, messages):
    """The value at a Foxglove message path like `/contacts.contacts[0].normal_force`, or a
    KeyError naming what is missing."""
    topic = max((t for t in messages if path == t or path.startswith(t + ".")), key=len, default=None)
    if topic is None:
        raise KeyError(f"no topic for {path}")
    value = messages[topic]
    for name, index in re.findall(r"\.([A-Za-z_0-9]+)(?:\[(\d+)\])?", path[len(topic):]):
        value = value[name]
        if index:
            value = value[int(index)]
    return value


def layout_paths(layout):
    for panel_id, config in layout["configById"].items():
        for series in config.get("paths", []):
            yield panel_id, series["value"]


def layout_topics(layout):
    topics = set()
    for panel_id, config in layout["configById"].items():
        topics |= set(config.get("topics", {}))
        if "topicPath" in config:
            topics.add(config["topicPath"])
    for _, path in layout_paths(layout):
        topics.add(path.split(".")[0])
    return topics


def test_layout_names_only_what_the_logs_contain(layout, logs):
    decoded = {key: messages_by_topic(path) for key, path in logs.items()}
    for key, (messages, frames) in decoded.items():
        missing = layout_topics(layout) - set(messages)
        assert not missing, (key, missing)
        assert layout["configById"]["3D!coopgrasp"]["followTf"] in frames
    for panel_id, path in layout_paths(layout):
        found = []
        for messages, _ in decoded.values():
            try:
                found.append(resolve(path, messages))
            except (KeyError, IndexError):
                pass
        assert found, (panel_id, path, "resolves in no shipped scenario's log")
        kind = str if path == "/solver.status" else (int, float)
        assert all(isinstance(v, kind) and not isinstance(v, bool) for v in found), (path, found)
    # Contact 2 exists in the three-arm scenarios only; friction limits where contacts have cones.
    messages, _ = decoded[("dual_panda_tray", "rapier")]
    with pytest.raises(KeyError):
        resolve("/contacts/actual.contacts[0].friction_limit", messages)
    messages, _ = decoded[("dual_ur5_box", "rapier")]
    assert resolve("/contacts/actual.contacts[0].friction_limit", messages) == pytest.approx(0.5 * resolve("/contacts/actual.contacts[0].normal_force", messages))


# --- the scene's link geometry, against Pinocchio and the STL files read here -----------------


def stl_bounds(path):
    """Axis-aligned bounds of a binary STL (80-byte header, count, 50-byte triangles)."""
    import numpy as np

    data = path.read_bytes()
    count = int(np.frombuffer(data, "<u4", 1, 80)[0])
    triangles = np.frombuffer(data, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count, 84)
    vertices = triangles["v"].reshape(-1, 3).astype(float)
    return vertices.min(0), vertices.max(0)


def test_scene_draws_each_ur5_link_as_its_collision_meshs_bounding_box(logs):
    import xml.etree.ElementTree as ET

    import numpy as np
    import pinocchio as pin

    urdf = ROOT / "scenarios" / "robots" / "ur5_robot.urdf"
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    messages, _ = messages_by_topic(logs[("dual_ur5_box", "rapier")])
    joints = messages["/robot1/joint_states"]["joints"]  # "left": base at (-0.55, 0, 0), no rotation
    q = np.array([j["position"] for j in joints])
    pin.framesForwardKinematics(model, data, q)
    base = pin.SE3(np.eye(3), np.array([-0.55, 0.0, 0.0]))
    cubes = messages["/scene"]["entities"][0]["cubes"]
    expected = 0
    for link in ET.parse(urdf).getroot().iter("link"):
        for collision in link.iter("collision"):
            mesh = collision.find("geometry/mesh")
            if mesh is None:
                continue
            rel = mesh.get("filename").split("robots/", 1)[1]  # package://example-robot-data/robots/<rel>
            lower, upper = stl_bounds(ROOT / "scenarios" / "robots" / rel)
            origin = collision.find("origin")
            xyz = np.fromstring(origin.get("xyz", "0 0 0"), sep=" ") if origin is not None else np.zeros(3)
            rpy = np.fromstring(origin.get("rpy", "0 0 0"), sep=" ") if origin is not None else np.zeros(3)
            world_from_mesh = base * data.oMf[model.getFrameId(link.get("name"))] * pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)
            centre = world_from_mesh.act((lower + upper) / 2)
            rotation = pin.Quaternion(world_from_mesh.rotation)
            size = upper - lower
            match = [
                c for c in cubes
                if np.allclose([c["size"][k] for k in "xyz"], size, atol=1e-9)
                and np.allclose([c["pose"]["position"][k] for k in "xyz"], centre, atol=1e-6)
                and abs(abs(np.dot([c["pose"]["orientation"][k] for k in "xyzw"], [rotation.x, rotation.y, rotation.z, rotation.w])) - 1) < 1e-9
            ]
            assert len(match) == 1, (link.get("name"), centre, size)
            expected += 1
    assert expected == 7
