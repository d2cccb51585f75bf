"""Recordings from real rigs (issue 30 §2): a stored virtual trial "recorded" as a Phantom Omni rig would
record it — ROS 1 and ROS 2 bags (rosbags' writers, the omni_common topics), an XDF file (the XDF byte
layout), a CSV — then imported with a mapping onto the same task: the samples come back (units, axes,
rates), penetration and segments are recomputed from the geometry and equal the original's, and bad input
names the file, the topic/stream/column and the sample."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest

from backend.analysis.datasets import build_datasets
from backend.analysis.progress import no_progress
from backend.analysis.segmenting import segments_of_trials
from backend.cohorts import run_cohort
from backend.db.engine import Database, Store
from backend.db.models import Protocol, ProtocolTask, Task, Trial
from backend.db.samples import read_trial
from backend.interchange.errors import InterchangeError
from backend.interchange.rigs.mapping import RigMapping
from backend.interchange.rigs.store import import_recording
from device.contract import COL, Phase
from tests.rig_files import EPOCH, write_bag, write_csv, write_xdf

pytestmark = pytest.mark.slow
XY = [COL["x"], COL["y"]]
FXY = [COL["fx"], COL["fy"]]


@pytest.fixture(scope="module")
def truth(tmp_path_factory):
    """A store with one virtual subject's trials on a path task and a target task."""
    tmp = tmp_path_factory.mktemp("rig")
    url = f"sqlite:///{tmp / 'truth.db'}"
    Database(url).startup()
    with Database(url).session() as s, s.begin():
        path = s.query(Task).filter_by(kind="path").order_by(Task.id).first()
        target = s.query(Task).filter_by(kind="target").order_by(Task.id).first()
        p = Protocol(name="rig")
        p.items = [ProtocolTask(position=0, task_id=path.id), ProtocolTask(position=1, task_id=target.id)]
        s.add(p)
    run_cohort(url, 1, 3, "rig", workers=1)
    trials = {}
    for tid in (1, 2):
        samples, meta = read_trial(url, tid)
        trials[meta["task_snapshot"]["kind"]] = {"id": tid, "samples": samples, "task_id": meta["task_id"]}
    return {"url": url, "tmp": tmp, **trials}


def _fresh(tmp_path):
    url = f"sqlite:///{tmp_path / 'dest.db'}"
    Database(url).startup()
    return url


def _n(url) -> int:
    with Database(url).session() as s:
        return s.query(Trial).count()


def _xyz(a: np.ndarray, cols: list[int]) -> np.ndarray:
    return np.column_stack([a[:, cols], np.zeros(len(a))])


def test_ros1_bag_with_the_omni_common_topics_round_trips(truth, tmp_path):
    """Default mapping: /phantom/pose (PoseStamped, m), /phantom/force_feedback (OmniFeedback, N),
    /phantom/joint_states; 1 kHz stamps in the epoch clock → the samples back, penetration and segments
    recomputed from the path task equal the original's, source "device" with the provenance."""
    a = truth["path"]["samples"]
    t = a[:, COL["t_sim"]]
    q = a[:, [COL["q0"], COL["q1"], COL["q2"]]]
    bag = write_bag(
        tmp_path / "omni.bag",
        {
            "/phantom/pose": ("pose", t, _xyz(a, XY)),
            "/phantom/force_feedback": ("omni", t, _xyz(a, FXY)),
            "/phantom/joint_states": ("joints", t, q),
        },
    )
    dest = _fresh(tmp_path)
    out = import_recording(dest, bag, "omni.bag", RigMapping(format="bag"), task_id=truth["path"]["task_id"],
                           subject_code="RIG-01")  # fmt: skip
    b, meta = read_trial(dest, out["trial_id"])
    assert meta["source"] == "device" and meta["subject_code"] == "RIG-01" and len(b) == len(a)
    np.testing.assert_allclose(b[:, XY], a[:, XY], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b[:, FXY], a[:, FXY], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(b[:, [COL["q0"], COL["q1"], COL["q2"]]], q, rtol=1e-9, atol=1e-12)
    follow = a[:, COL["phase"]] == Phase.FOLLOW
    np.testing.assert_allclose(b[follow, COL["penetration"]], a[follow, COL["penetration"]], atol=1e-12)
    assert [(s.start, s.end) for s in segments_of_trials(Store(dest), [out["trial_id"]])] == [
        (s.start, s.end) for s in segments_of_trials(Store(truth["url"]), [truth["path"]["id"]])
    ]
    prov = meta["params"]["rig"]
    assert prov["format"] == "bag" and prov["streams"]["position"]["source"] == "topic /phantom/pose"
    assert abs(prov["streams"]["force"]["rate_hz"] - 1000) < 1 and prov["resampling"]["samples"] == len(a)
    assert abs(meta["started_at"].timestamp() - EPOCH) < 1e-3
    again = import_recording(dest, bag, "omni.bag", RigMapping(format="bag"), task_id=truth["path"]["task_id"])
    assert again["trial_id"] is None and again["skipped"] == out["trial_id"] and _n(dest) == 1
    # the target trial too, then the analysis chain: datasets of both kinds, the originals' segments and labels
    c = truth["target"]["samples"]
    tc = c[:, COL["t_sim"]]
    bag2 = write_bag(tmp_path / "omni2.bag", {"/phantom/pose": ("pose", tc, _xyz(c, XY)),
                                              "/phantom/force_feedback": ("omni", tc, _xyz(c, FXY))})  # fmt: skip
    second = import_recording(dest, bag2, "omni2.bag", RigMapping(format="bag"), task_id=truth["target"]["task_id"])
    built = build_datasets(no_progress, Store(dest), {"source": "device"}, method="random", seed=0)
    assert sorted(d["kind"] for d in built["datasets"]) == ["path", "target"]
    new = segments_of_trials(Store(dest), [out["trial_id"], second["trial_id"]])
    orig = segments_of_trials(Store(truth["url"]), [truth["path"]["id"], truth["target"]["id"]])
    assert [(x.start, x.end, x.label) for x in new] == [(x.start, x.end, x.label) for x in orig]
    assert all(x.truth is None for x in new)  # a rig records no ground-truth intent


def test_ros2_bag_zip_with_a_measured_wrench_in_mm_and_a_500_hz_sensor(truth, tmp_path):
    """A ROS 2 bag folder (zipped) with the pose in mm on another topic, a WrenchStamped force sensor at
    500 Hz with jittered stamps, and the rig's y and z swapped: mapped, it gives the target trial back."""
    a = truth["target"]["samples"]
    t = a[:, COL["t_sim"]]
    rng = np.random.default_rng(1)
    rig_pos = np.column_stack([a[:, COL["x"]], np.zeros(len(a)), a[:, COL["y"]]]) * 1000  # y up in the rig: z
    tf = t[::2] + np.r_[0.0, rng.uniform(-1e-4, 1e-4, len(t[::2]) - 1)]  # the sensor starts with the pose
    ff = np.column_stack([np.interp(tf, t, a[:, COL["fx"]]), np.zeros(len(tf)), np.interp(tf, t, a[:, COL["fy"]])])
    folder = write_bag(
        tmp_path / "bag2",
        {"/touch/pose": ("pose", t, rig_pos), "/ft/wrench": ("wrench", tf, ff)},
        ros1=False,
    )
    zpath = tmp_path / "bag2.zip"
    with zipfile.ZipFile(zpath, "w") as z:
        for p in folder.rglob("*"):
            z.write(p, p.relative_to(tmp_path).as_posix())
    m = RigMapping(format="bag", pose_topic="/touch/pose", force_topic="/ft/wrench", joint_topic=None,
                   position_unit="mm", axes=["x", "z", "y"])  # fmt: skip
    dest = _fresh(tmp_path)
    out = import_recording(dest, zpath, "bag2.zip", m, task_id=truth["target"]["task_id"])
    b, meta = read_trial(dest, out["trial_id"])
    n = len(b)
    assert len(a) - 3 <= n <= len(a) and meta["task_snapshot"]["kind"] == "target"
    assert abs(meta["params"]["rig"]["resampling"]["t0_source_s"] - t[0]) < 1e-6  # the grid starts at the pose's
    orig = a[:n]
    np.testing.assert_allclose(b[:, XY], orig[:, XY], atol=1e-6)
    # the 500 Hz force, interpolated back to 1 kHz: within the force's own change over 2 ms
    step = np.abs(np.diff(a[:, FXY], axis=0)).max()
    assert np.abs(b[:, FXY] - orig[:, FXY]).max() < 3 * step
    inside = orig[:, COL["penetration"]] > 0
    assert inside.sum() > 50
    np.testing.assert_allclose(b[inside, COL["penetration"]], orig[inside, COL["penetration"]], atol=1e-6)
    assert np.array_equal(b[inside, COL["element"]], orig[inside, COL["element"]])
    assert meta["params"]["rig"]["streams"]["force"]["rate_hz"] == pytest.approx(500, rel=0.05)


def test_xdf_of_aclab_channel_labels_and_csv_with_a_column_mapping(truth, tmp_path):
    a = truth["path"]["samples"]
    t = 5000.0 + a[:, COL["t_sim"]]  # an LSL clock
    labels = [("x", "m"), ("y", "m"), ("z", "m"), ("fx", "N"), ("fy", "N"), ("fz", "N")]
    vals = np.column_stack([a[:, XY], np.zeros(len(a)), a[:, FXY], np.zeros(len(a))])
    xdf = write_xdf(tmp_path / "rec.xdf", [("aclab-samples", labels, t, vals)])
    dest = _fresh(tmp_path)
    out = import_recording(dest, xdf, "rec.xdf", RigMapping(format="xdf"), task_id=truth["path"]["task_id"])
    b, meta = read_trial(dest, out["trial_id"])
    np.testing.assert_allclose(b[:, XY + FXY], a[:, XY + FXY], atol=1e-9)
    assert meta["started_at"].isoformat() == "2025-12-17T19:33:20+00:00"
    rows = np.column_stack([a[:, COL["t_sim"]] * 1000, a[:, XY] * 1000, a[:, FXY] * 1000])  # ms, mm, mN
    csv = write_csv(tmp_path / "rec.csv", ["time_ms", "px", "py", "Fx", "Fy"], rows)
    m = RigMapping(format="csv", time_column="time_ms", time_unit="ms", position_columns=["px", "py"],
                   force_columns=["Fx", "Fy"], position_unit="mm", force_unit="mN",
                   started_at="2025-12-17T10:00:00+01:00")  # fmt: skip
    out = import_recording(dest, csv, "rec.csv", m, task_id=truth["path"]["task_id"])
    b, meta = read_trial(dest, out["trial_id"])
    np.testing.assert_allclose(b[:, XY + FXY], a[:, XY + FXY], rtol=1e-12, atol=1e-15)
    assert meta["started_at"].isoformat() == "2025-12-17T09:00:00+00:00"
    assert meta["params"]["rig"]["streams"]["position"]["source"] == "columns ['px', 'py']"


def _bag(tmp_path, a, *, t=None, name="b.bag", **topics):
    t = a[:, COL["t_sim"]] if t is None else t
    base = {"/phantom/pose": ("pose", t, _xyz(a, XY)), "/phantom/force_feedback": ("omni", t, _xyz(a, FXY))}
    return write_bag(tmp_path / name, {**base, **topics})


@pytest.mark.parametrize(
    "case, column, row, words",
    [
        ("missing topic", "topic /phantom/pose", None, "no such topic in the bag (topics: /phantom/force_feedback"),
        ("time back", "topic /phantom/pose", 699, "time not increasing"),  # the bag holds it in time order
        ("gap", "topic /phantom/pose", 500, "gap of 0.201 s"),
        ("nan", "topic /phantom/force_feedback", 300, "value is not a finite number"),
        ("force in mN", "fx", None, "1e+03 × K·penetration"),
    ],
)
def test_bad_bags_name_file_topic_and_sample_and_store_nothing(truth, tmp_path, case, column, row, words):
    a = truth["path"]["samples"][:3000].copy()
    t = a[:, COL["t_sim"]]
    if case == "missing topic":
        bag = write_bag(tmp_path / "b.bag", {"/phantom/force_feedback": ("omni", t, _xyz(a, FXY))})
    elif case == "time back":
        t2 = t.copy()
        t2[700] = t2[698]
        bag = _bag(tmp_path, a, **{"/phantom/pose": ("pose", t2, _xyz(a, XY))})
    elif case == "gap":
        t2 = t.copy()
        t2[500:] += 0.2
        bag = _bag(tmp_path, a, **{"/phantom/pose": ("pose", t2, _xyz(a, XY))})
    elif case == "nan":
        f = _xyz(a, FXY)
        f[300, 0] = np.nan
        bag = _bag(tmp_path, a, **{"/phantom/force_feedback": ("omni", t, f)})
    else:
        a = truth["path"]["samples"]
        bag = _bag(tmp_path, a, **{"/phantom/force_feedback": ("omni", a[:, 0], _xyz(a, FXY) * 1000)})
    dest = _fresh(tmp_path)
    with pytest.raises(InterchangeError) as err:
        import_recording(dest, bag, "b.bag", RigMapping(format="bag"), task_id=truth["path"]["task_id"])
    e = err.value
    assert (e.file, e.column, e.row) == ("b.bag", column, row) and words in e.reason, str(e)
    assert _n(dest) == 0


def test_bad_xdf_and_csv_name_the_stream_channel_column_and_row(truth, tmp_path):
    a = truth["path"]["samples"][:2000]
    t = a[:, COL["t_sim"]]
    vals = np.column_stack([a[:, XY], a[:, FXY]])
    xdf = write_xdf(tmp_path / "r.xdf", [("rig", [("x", "m"), ("y", "m"), ("fx", "N"), ("fy", "N")], t, vals)])
    dest, task = _fresh(tmp_path), truth["path"]["task_id"]
    with pytest.raises(InterchangeError, match=r"r.xdf, stream 'aclab-samples': no such stream .*rig"):
        import_recording(dest, xdf, "r.xdf", RigMapping(format="xdf"), task_id=task)
    m = RigMapping(format="xdf", position_stream="rig", force_stream="rig", position_channels=["x", "y"],
                   force_channels=["Fx", "fy"])  # fmt: skip
    with pytest.raises(InterchangeError, match=r"no channel labelled 'Fx'"):
        import_recording(dest, xdf, "r.xdf", m, task_id=task)
    m = m.model_copy(update={"force_channels": ["fx", "fy"], "position_unit": "mm"})
    with pytest.raises(InterchangeError, match=r"channel 'x' is in 'm', the mapping says 'mm'"):
        import_recording(dest, xdf, "r.xdf", m, task_id=task)
    cut = tmp_path / "cut.xdf"
    cut.write_bytes(xdf.read_bytes()[: len(xdf.read_bytes()) // 2])  # a recording cut off mid-chunk
    m = m.model_copy(update={"position_unit": "m"})
    with pytest.raises(InterchangeError, match=r"cut.xdf: damaged XDF file"):
        import_recording(dest, cut, "cut.xdf", m, task_id=task)
    rows = np.column_stack([t, vals])
    path = write_csv(tmp_path / "r.csv", ["t", "x", "y", "fx", "fy"], rows)
    text = path.read_text().splitlines()
    text[1 + 42] = text[1 + 42].replace(text[1 + 42].split(",")[2], "oops", 1)
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(InterchangeError) as err:
        import_recording(dest, path, "r.csv", RigMapping(format="csv"), task_id=task)
    assert (err.value.column, err.value.row) == ("column 'y'", 42) and "not a number ('oops')" in err.value.reason
    with pytest.raises(InterchangeError, match=r"r.csv, column 'time': no such column"):
        import_recording(dest, path, "r.csv", RigMapping(format="csv", time_column="time"), task_id=task)
    with pytest.raises(InterchangeError, match="no task 9999"):
        import_recording(dest, path, "r.csv", RigMapping(format="csv"), task_id=9999)
    with pytest.raises(InterchangeError, match="subject_code"):
        import_recording(dest, path, "r.csv", RigMapping(format="csv"), task_id=task, subject_code="<b>")
    assert _n(dest) == 0


def test_cli_import_recording_with_map_options(truth, tmp_path):
    import os
    import subprocess
    import sys

    from tests.support import ROOT

    a = truth["path"]["samples"][:4000]
    csv = write_csv(
        tmp_path / "r.csv", ["t", "px", "py", "fx", "fy"], np.column_stack([a[:, 0], a[:, XY] * 1000, a[:, FXY]])
    )
    env = dict(os.environ, ACLAB_DATA_DIR=str(tmp_path / "data"), DATABASE_URL=_fresh(tmp_path))

    def run(*args):
        cmd = [
            sys.executable,
            "-m",
            "backend.cli",
            "import-recording",
            str(csv),
            "--task",
            str(truth["path"]["task_id"]),
        ]
        return subprocess.run([*cmd, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)

    r = run("--map", "position_columns=px,py", "--map", "position_unit=mm", "--subject", "CLI-1")
    assert r.returncode == 0, r.stderr
    assert "imported trial 1 (source 'device', 4000 samples at 1 kHz)" in r.stdout and "penetration" in r.stdout
    r = run("--map", "position_unit=km")
    assert r.returncode == 2 and "mapping position_unit" in r.stderr
    r = run("--map", "position_columns=px,py")  # positions in mm read as m: off the task, forces implausible
    assert r.returncode == 2 and "r.csv" in r.stderr
    assert _n(env["DATABASE_URL"]) == 1
