"""A BIDS-Motion-style copy of an exported study (docs/interchange.md "BIDS-Motion layout"), beside the Parquet
files, for readers without Parquet (MATLAB, R, a spreadsheet) and for BIDS tools.

    bids/dataset_description.json, README, participants.tsv, participants.json
    bids/sub-<label>/motion/sub-<label>_task-<task>_tracksys-omni_run-<n>_motion.tsv    (no header, BIDS)
    bids/sub-<label>/motion/sub-<label>_task-<task>_tracksys-omni_run-<n>_channels.tsv  (name, units, …)
    bids/sub-<label>/motion/sub-<label>_task-<task>_tracksys-omni_run-<n>_channels.json (code tables)
    bids/sub-<label>/motion/sub-<label>_task-<task>_tracksys-omni_run-<n>_motion.json   (sidecar)

Labels are alphanumeric (BIDS): the subject code without its other characters (`C1-V01` → `C1V01`, a suffix
on a clash; participants.tsv maps each label back to its code; no subject: `sub-none`), the task `<kind><id>`
(`path3`).  Values are written as Arrow's shortest round-trip decimal text (`float(text)` gives the stored
float64 back bit for bit); NaN is `n/a`.  The channels are MOTION_CHANNELS, in that order (the others —
commanded torques, boundary forces, t_cpu — stay in the Parquet file).
"""

from __future__ import annotations

import json
import re

import numpy as np
import pyarrow as pa
import pyarrow.csv as pcsv

from device.contract import CHANNELS, COL, FS, Phase

# (channel, BIDS type, component, tracked point, description)
MOTION_CHANNELS: tuple[tuple[str, str, str, str, str], ...] = (
    ("t_sim", "LATENCY", "n/a", "n/a", "time of the sample since the trial's start (servo clock)"),
    ("x", "POS", "x", "tip", "tip position"),
    ("y", "POS", "y", "tip", "tip position"),
    ("z", "POS", "z", "tip", "tip position"),
    ("vx", "VEL", "x", "tip", "tip velocity (FOAW estimate)"),
    ("vy", "VEL", "y", "tip", "tip velocity (FOAW estimate)"),
    ("vz", "VEL", "z", "tip", "tip velocity (FOAW estimate)"),
    ("hx", "POS", "x", "hand", "hand (operator input) position"),
    ("hy", "POS", "y", "hand", "hand (operator input) position"),
    ("hz", "POS", "z", "hand", "hand (operator input) position"),
    ("q0", "JNTANG", "n/a", "joint0", "joint angle"),
    ("q1", "JNTANG", "n/a", "joint1", "joint angle"),
    ("q2", "JNTANG", "n/a", "joint2", "joint angle"),
    ("fx", "MISC", "x", "tip", "constraint force on the tip"),
    ("fy", "MISC", "y", "tip", "constraint force on the tip"),
    ("fz", "MISC", "z", "tip", "constraint force on the tip"),
    ("penetration", "MISC", "n/a", "tip", "depth past the constraint (> 0: violating)"),
    ("xeq_x", "POS", "x", "constraint_point", "closest point of the constraint"),
    ("xeq_y", "POS", "y", "constraint_point", "closest point of the constraint"),
    ("element", "MISC", "n/a", "n/a", "path: nearest obstacle index; target: active wall (-1: none)"),
    ("saturated", "MISC", "n/a", "n/a", "torque saturation (code table)"),
    ("intent", "MISC", "n/a", "n/a", "ground-truth intent (code table)"),
    ("phase", "MISC", "n/a", "n/a", "task-flow phase (code table)"),
)
CODE_TABLES = {
    "phase": {str(int(p)): p.label for p in Phase},
    "intent": {"1": "intentional", "-1": "unintentional", "0": "unknown (a person at the mouse, or a rig)"},
    "saturated": {"0": "torques within the motor limits", "1": "torques scaled down to the limits"},
}
UNITS_BY_NAME = dict(CHANNELS)
BIDS_UNITS = {"1": "n/a", "N·m": "N.m"}  # BIDS units are plain ASCII


def label(code: str | None, used: dict[str, str]) -> str:
    """An alphanumeric BIDS label for a subject code, unique within `used` (label → code)."""
    if code is None:
        return "none"
    base = re.sub(r"[^A-Za-z0-9]", "", code) or "subject"
    out, k = base, 1
    while out in used and used[out] != code:
        k += 1
        out = f"{base}x{k}"
    used[out] = code
    return out


def stem(sub: str, task: str, run: int) -> str:
    return f"sub-{sub}/motion/sub-{sub}_task-{task}_tracksys-omni_run-{run}"


def motion_tsv(samples: np.ndarray) -> bytes:
    """The MOTION_CHANNELS of a trial as a headerless TSV (shortest round-trip decimals, NaN as n/a)."""
    cols = [pa.array(samples[:, COL[name]], from_pandas=True) for name, *_ in MOTION_CHANNELS]
    table = pa.table(cols, names=[name for name, *_ in MOTION_CHANNELS])
    sink = pa.BufferOutputStream()
    opts = pcsv.WriteOptions(include_header=False, delimiter="\t", null_string="n/a", quoting_style="none")
    pcsv.write_csv(table, sink, opts)
    return sink.getvalue().to_pybytes()


def _tsv(header: list[str], rows: list[list]) -> bytes:
    text = "\t".join(header) + "\n" + "".join("\t".join(str(v) for v in r) + "\n" for r in rows)
    return text.encode()


def channels_tsv() -> bytes:
    rows = [
        [n, BIDS_UNITS.get(UNITS_BY_NAME[n], UNITS_BY_NAME[n]), typ, comp, point, f"{FS:g}", desc]
        for n, typ, comp, point, desc in MOTION_CHANNELS
    ]
    header = ["name", "units", "type", "component", "tracked_point", "sampling_frequency", "description"]
    return _tsv(header, rows)


def channels_json() -> bytes:
    doc = {
        name: {
            "Description": desc,
            "Units": UNITS_BY_NAME[name],
            **({"Levels": CODE_TABLES[name]} if name in CODE_TABLES else {}),
        }
        for name, _, _, _, desc in MOTION_CHANNELS
    }
    return json.dumps(doc, indent=1, ensure_ascii=False).encode()


def motion_json(task: dict, trial: dict, n: int) -> bytes:
    doc = {
        "TaskName": task["label"],
        "TaskDescription": f"{task['kind']} task {task.get('name') or ''}".strip(),
        "SamplingFrequency": FS,
        "SamplingFrequencyEffective": FS,
        "TrackingSystemName": "aclab simulated Phantom Omni" if trial.get("source") != "device" else "haptic device",
        "RecordingDuration": n / FS,
        "MotionChannelCount": len(MOTION_CHANNELS),
        "POSChannelCount": sum(1 for c in MOTION_CHANNELS if c[1] == "POS"),
        "VELChannelCount": sum(1 for c in MOTION_CHANNELS if c[1] == "VEL"),
        "JNTANGChannelCount": sum(1 for c in MOTION_CHANNELS if c[1] == "JNTANG"),
        "MISCChannelCount": sum(1 for c in MOTION_CHANNELS if c[1] == "MISC"),
        "LATENCYChannelCount": 1,
        "aclab": {k: trial.get(k) for k in ("id", "source", "status", "started_at", "ended_at", "m", "q")},
    }
    return json.dumps(doc, indent=1, default=str).encode()


def participants(subjects: list[dict], labels: dict[str, str]) -> dict[str, bytes]:
    """participants.tsv and its sidecar (codes, never names)."""
    by_code = {v: k for k, v in labels.items()}
    rows = [
        [f"sub-{by_code[s['code']]}", s["code"], s.get("age_band") or "n/a", s.get("handedness") or "n/a"]
        for s in subjects
        if s["code"] in by_code
    ]
    side = {
        "aclab_code": {"Description": "the subject's pseudonymous code in aclab (never a name)"},
        "age_band": {"Description": "age band, as entered"},
        "handedness": {
            "Description": "handedness",
            "Levels": {"left": "left", "right": "right", "ambidextrous": "both"},
        },
    }
    return {
        "participants.tsv": _tsv(["participant_id", "aclab_code", "age_band", "handedness"], rows),
        "participants.json": json.dumps(side, indent=1).encode(),
    }


def dataset_files(name: str, version: str) -> dict[str, bytes]:
    desc = {
        "Name": name,
        "BIDSVersion": "1.10.0",
        "DatasetType": "raw",
        "GeneratedBy": [{"Name": "aclab", "Version": version, "Description": "Active Constraint Lab export"}],
    }
    readme = (
        "Exported by aclab (Active Constraint Lab).  One run per trial: *_motion.tsv holds the samples at 1 kHz "
        "(no header; the columns are listed in *_channels.tsv with their units, code tables in *_channels.json); "
        "the Parquet files in ../trials/ hold every channel bit for bit.\n"
    )
    return {"dataset_description.json": json.dumps(desc, indent=1).encode(), "README": readme.encode()}
