"""The parsers of the `aclab` sub-commands (argparse only, so building them is instant).  Each sets
`func` to its implementation as "module:function"; backend/cli/__init__.py imports that module only when the
command runs."""

from __future__ import annotations

import argparse

from device.adaptation import POLICIES
from device.contract import DEFAULT_PROTOCOL_NAME
from models.net_modes import DEFAULT_MODE
from models.online_settings import CALIBRATION_METHODS as METHODS
from models.online_settings import DECISION_PERIOD, RULES

DEV_PASSWORD = "aclab-dev-password"  # ≥ 12 characters; `aclab serve` refuses it off loopback


def serve(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="start the lab service (FastAPI under uvicorn)")
    p.add_argument("--host", default=None, help="listen address (default ACLAB_HOST or 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="port (default ACLAB_PORT or 8000)")
    p.set_defaults(func="backend.cli.serve:run")


def db(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("init-db", help="create/upgrade the database and load the default protocol once")
    p.add_argument(
        "--dev-operator",
        action="store_true",
        help=f"if no operator exists, create one with ACLAB_OPERATOR_PASSWORD or {DEV_PASSWORD!r} "
        "(local development only)",
    )
    p.set_defaults(func="backend.cli.db:init_db")
    p = sub.add_parser("create-operator", help="set the operator password (stored scrypt-hashed)")
    p.add_argument("--name", default="operator", help="operator name (default: operator)")
    p.add_argument("--password-stdin", action="store_true", help="read the password from standard input")
    p.set_defaults(func="backend.cli.db:create_operator")


def _worker_timeout(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--worker-timeout",
        type=float,
        default=30.0,
        help="with Dask: fail (and mark the work failed) after this many seconds without any worker (default 30)",
    )


def simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate a virtual cohort and store its trials")
    p.add_argument("--subjects", type=int, default=12, help="number of virtual subjects (default 12)")
    p.add_argument("--seed", type=int, default=1, help="cohort seed (default 1): same seed, same cohort")
    p.add_argument(
        "--protocol", default=DEFAULT_PROTOCOL_NAME, help=f"protocol name or id (default {DEFAULT_PROTOCOL_NAME})"
    )
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument(
        "--scheduler",
        default=None,
        help="run the trials on this Dask scheduler (tcp://HOST:PORT) instead of a local process pool",
    )
    p.add_argument(
        "--dask",
        action="store_true",
        help="run the trials on a local Dask cluster of --workers processes (127.0.0.1 only)",
    )
    _worker_timeout(p)
    p.add_argument(
        "--preset",
        default="novice",
        help="population preset: novice (default), expert, easy (the first, easier subject model, for regression) "
        "or learning (novice people who practise and tire over the session)",
    )
    p.set_defaults(func="backend.cli.simulate:run")


def calibrate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="print the calibration table of a virtual cohort")
    p.add_argument("--cohort", type=int, default=None, help="id of a stored cohort")
    p.add_argument("--subjects", type=int, default=12, help="simulate this many subjects (no --cohort)")
    p.add_argument("--seed", type=int, default=1, help="seed of the simulated cohort (no --cohort)")
    p.add_argument(
        "--preset",
        default=None,
        help="population preset of the simulated cohort: novice (default), expert, easy or learning (no --cohort)",
    )
    p.add_argument("--workers", type=int, default=2, help="worker processes when simulating")
    p.add_argument("--bootstrap", type=int, default=200, help="bootstrap rounds over subjects (default 200)")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.set_defaults(func="backend.cli.calibrate:run")


def analyse(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("analyse", help="run segments → datasets → training → evaluation → report on the store")
    p.add_argument("--seed", type=int, default=0, help="seed of the dataset split and of the classifiers (default 0)")
    p.add_argument("--out", default=None, help="folder for the report files (default <data dir>/reports/<report id>)")
    p.add_argument(
        "--mode",
        choices=("whole", "prefixes", "both"),
        default=DEFAULT_MODE,
        help=f"net training vectors: whole segments (thesis) or prefixes (default {DEFAULT_MODE}, as "
        "measured); both = the headline trains the nets both ways side by side (the report's split uses "
        f"{DEFAULT_MODE})",
    )
    p.add_argument(
        "--method",
        choices=("random", "subject"),
        default="random",
        help="dataset split: stratified random halves or by subject (default random)",
    )
    p.add_argument(
        "--source",
        choices=("mouse", "virtual", "device", "imported"),
        default=None,
        help="only trials of this source (default all)",
    )
    p.add_argument(
        "--classifiers",
        default="hmm,stnn,spnn,baseline,contact_time",
        help="comma-separated classifier names (default hmm,stnn,spnn,baseline,contact_time)",
    )
    p.add_argument("--title", default="aclab study", help="report title")
    p.add_argument(
        "--headline",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also run the held-out protocol over the store's virtual cohorts (each split by subject, operating "
        "points from other subjects, intervals over cohorts and subjects) and write headline.json beside the "
        "report (default on; --no-headline: the report only)",
    )
    p.add_argument(
        "--cohorts",
        default="",
        help="comma-separated cohort ids of the headline (default every cohort in the store)",
    )
    p.add_argument(
        "--boot",
        type=int,
        default=1000,
        help="bootstrap resamples of every interval (default 1000; 0 = none)",
    )
    p.add_argument("--boot-seed", type=int, default=0, help="seed of the bootstrap (default 0)")
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help="processes of the training pool (the HMMs' EM restarts; the other classifiers fit alongside) and of "
        "the headline's recognisers (default 1)",
    )
    p.set_defaults(func="backend.cli.analyse:run")


def backup(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("backup", help="copy the whole database to PATH (consistent while the server runs)")
    p.add_argument("path", help="the backup file to write")
    p.set_defaults(func="backend.cli.backup:backup_cmd")
    p = sub.add_parser("restore", help="replace the database with the backup at PATH (server stopped)")
    p.add_argument("path", help="a file written by `aclab backup`")
    p.set_defaults(func="backend.cli.backup:restore_cmd")


def interchange(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a study folder of Parquet trial files with a checksummed manifest")
    sel = p.add_mutually_exclusive_group(required=True)
    sel.add_argument("--protocol", default=None, help="the finished trials of this protocol's tasks (name or id)")
    sel.add_argument("--cohort", type=int, default=None, help="the trials of this cohort (id)")
    sel.add_argument("--trials", default=None, help="comma-separated trial ids")
    p.add_argument("--out", required=True, help="the study folder to write (new or empty)")
    p.set_defaults(func="backend.cli.interchange:export")
    p = sub.add_parser("import", help="import a study folder, its zip, or one Parquet trial file")
    p.add_argument("path", help="study folder, .zip or .parquet file")
    p.set_defaults(func="backend.cli.interchange:import_")
    p = sub.add_parser(
        "import-recording",
        help="a rig's recording (ROS bag or bag folder, .xdf, .csv) as a trial with source 'device'",
    )
    p.add_argument("path", help=".bag file, ROS 2 bag folder or its .zip, .xdf, .csv")
    p.add_argument("--task", type=int, required=True, help="id of the aclab task the recording was made on")
    p.add_argument("--subject", default=None, help="the subject's code")
    p.add_argument("--format", choices=("bag", "xdf", "csv"), default=None, help="default: from the file name")
    p.add_argument(
        "--map",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a mapping field (docs/interchange.md), e.g. pose_topic=/touch/pose, position_unit=mm, "
        "position_columns=px,py (repeatable)",
    )
    p.set_defaults(func="backend.cli.interchange:import_recording")


def sweep(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="a cohort plus the analysis chain per point of a grid of task and population parameters; "
        "a report of detection latency and AUC against each parameter",
    )
    p.add_argument(
        "--tube-radius",
        default=None,
        help="tube radii of the path tasks, m, comma-separated (e.g. 0.0005,0.001; default: the protocol's own)",
    )
    p.add_argument(
        "--stiffness",
        default=None,
        help="constraint stiffness K of every task, N/m, comma-separated (e.g. 300,800; default: the protocol's own)",
    )
    p.add_argument("--preset", default="novice", help="population presets, comma-separated (default novice)")
    p.add_argument("--seeds", default="1", help="cohort seeds, comma-separated (default 1)")
    p.add_argument("--subjects", type=int, default=6, help="virtual subjects per point (default 6)")
    p.add_argument(
        "--protocol", default=DEFAULT_PROTOCOL_NAME, help=f"protocol name or id (default {DEFAULT_PROTOCOL_NAME})"
    )
    p.add_argument(
        "--classifiers",
        default="baseline,contact_time,hmm",
        help="classifiers fitted per point (default baseline,contact_time,hmm)",
    )
    p.add_argument("--method", choices=("random", "subject"), default="random", help="dataset split (default random)")
    p.add_argument("--boot", type=int, default=200, help="cluster-bootstrap resamples over subjects (default 200)")
    p.add_argument("--boot-seed", type=int, default=0, help="seed of the bootstrap (default 0)")
    p.add_argument("--workers", type=int, default=2, help="worker processes running the points (default 2)")
    p.add_argument(
        "--scheduler",
        default=None,
        help="run the points (cohort and analysis) on this Dask scheduler (tcp://HOST:PORT); its workers must "
        "reach the store (DATABASE_URL)",
    )
    p.add_argument("--dask", action="store_true", help="run the points on a local Dask cluster of --workers processes")
    _worker_timeout(p)
    p.add_argument("--out", default=None, help="report folder (default <data dir>/sweeps/<sweep id>)")
    p.add_argument("--name", default="sweep", help="name of the sweep")
    p.set_defaults(func="backend.cli.sweep:run")


def replay(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="re-run a stored trial through a fitted model and an adaptation policy: the score, decision and "
        "assistance scale the adaptive constraint would have produced",
    )
    p.add_argument("--trial", type=int, required=True, help="id of the stored trial")
    p.add_argument("--model", required=True, help="id of a stored fitted model, or a model file (.npz)")
    p.add_argument("--policy", choices=POLICIES, default="yield", help="adaptation policy (default yield)")
    p.add_argument("--sp", type=float, default=0.95, help="specificity level of Γ, in (0, 1] (default 0.95)")
    p.add_argument("--gamma", type=float, default=None, help="Γ itself (default: from the model's validation set)")
    p.add_argument(
        "--period", type=int, default=DECISION_PERIOD, help=f"samples between decisions (default {DECISION_PERIOD})"
    )
    p.add_argument("--rule", choices=RULES, default="revert", help="decision rule (default revert)")
    p.add_argument("--floor", type=float, default=None, help="yield/modulate: lowest scale of K and D (default 0.1)")
    p.add_argument("--ramp", type=float, default=None, help="yield: time from 1 to the floor, s (default 0.1)")
    p.add_argument("--restore", type=float, default=None, help="yield: time back to 1 after a revert, s (default 0.1)")
    p.add_argument("--hard", default="", help="comma-separated element indices that never yield")
    p.add_argument("--calibration", choices=METHODS, default="isotonic", help="modulate: p(score) by isotonic or platt")
    p.add_argument("--csv", default=None, help="write t_sim, segment, score, decision, scale, p to this CSV file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func="backend.cli.replay:run")


def adaptive_study(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "adaptive-study",
        help="virtual subjects run the tasks with the fixed and the adaptive constraint (counterbalanced); "
        "push force, time, accidental penetration, false yields and latency compared over subjects",
    )
    p.add_argument("--subjects", type=int, default=6, help="study subjects (default 6)")
    p.add_argument("--seed", type=int, default=1, help="study seed (default 1)")
    p.add_argument("--policy", choices=("yield", "modulate"), default="yield", help="adaptive policy (default yield)")
    p.add_argument("--sp", type=float, default=0.9, help="specificity level of Γ, in (0, 1] (default 0.9)")
    p.add_argument("--train-subjects", type=int, default=6, help="training-cohort subjects (default 6)")
    p.add_argument("--model", default="baseline", help="classifier fitted on the training cohort (default baseline)")
    p.add_argument("--preset", default="novice", help="population preset (default novice)")
    p.add_argument("--tasks", default="0,10", help="indices of default-protocol tasks, comma-separated (default 0,10)")
    p.add_argument("--floor", type=float, default=None, help="lowest scale of K and D (default 0.1)")
    p.add_argument("--ramp", type=float, default=None, help="yield: time from 1 to the floor, s (default 0.1)")
    p.add_argument("--restore", type=float, default=None, help="yield: time back to 1 after a revert, s (default 0.1)")
    p.add_argument("--boot", type=int, default=1000, help="bootstrap resamples over subjects (default 1000)")
    p.add_argument("--boot-seed", type=int, default=0, help="seed of the bootstrap (default 0)")
    p.add_argument("--out", default=None, help="report folder (default <data dir>/adaptive/seed<seed>)")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p.set_defaults(func="backend.cli.adaptive_study:run")


COMMANDS = [serve, db, simulate, calibrate, analyse, backup, interchange, sweep, replay, adaptive_study]
