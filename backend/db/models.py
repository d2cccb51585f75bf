"""SQLAlchemy 2.x ORM models of the aclab store (issue 3 §2; docs/contracts.md).

Portable column types only (JSON, LargeBinary, DateTime) so that DATABASE_URL may point at PostgreSQL.
The tables of later stages (cohorts, segments, datasets, dataset_segments, fitted_models, evaluations,
reports) are generic: a name/kind, a JSON column, a blob, a creation time and their foreign keys.
"""

from __future__ import annotations

from datetime import UTC, datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
    false,
    text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

from device.tasks import TaskSpec, parse_spec


class TrialSource(StrEnum):
    """Where a trial's samples came from (trials.source)."""

    MOUSE = "mouse"
    VIRTUAL = "virtual"
    DEVICE = "device"
    IMPORTED = "imported"  # aclab import (backend/interchange)


class TrialStatus(StrEnum):
    """A trial row's status (trials.status): running until its writer ends it."""

    RUNNING = "running"
    COMPLETED = "completed"
    INTERRUPTED = "interrupted"
    ABORTED = "aborted"


class SessionStatus(StrEnum):
    """A subject session's stored status (subject_sessions.status)."""

    CREATED = "created"
    RUNNING = "running"
    COMPLETED = "completed"
    ABORTED = "aborted"
    REVOKED = "revoked"  # its link was revoked (POST /api/sessions/{id}/revoke)


# the values as plain strings (messages and SQL IN lists)
TRIAL_SOURCES = tuple(v.value for v in TrialSource)
TRIAL_STATUSES = tuple(v.value for v in TrialStatus)
SESSION_STATUSES = tuple(v.value for v in SessionStatus)
ENDED_TRIAL_STATUSES = tuple(v.value for v in TrialStatus if v is not TrialStatus.RUNNING)
ENDED_SESSION_STATUSES = (SessionStatus.ABORTED.value, SessionStatus.REVOKED.value, SessionStatus.COMPLETED.value)
HANDEDNESS = ("left", "right", "ambidextrous")


def utcnow() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator):
    """Timezone-aware UTC datetimes on every backend (SQLite hands back naive values)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value, dialect):
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        return value

    def process_result_value(self, value, dialect):
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        return value


class Base(DeclarativeBase):
    type_annotation_map = {dict[str, Any]: JSON, list[Any]: JSON, datetime: UTCDateTime()}


class WorkspaceSettings(Base):
    """The one workspace row (thesis Fig. 2.6), SI units."""

    __tablename__ = "workspace_settings"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    x_min: Mapped[float] = mapped_column(Float)
    x_max: Mapped[float] = mapped_column(Float)
    y_min: Mapped[float] = mapped_column(Float)
    y_max: Mapped[float] = mapped_column(Float)
    z_min: Mapped[float] = mapped_column(Float)
    z_max: Mapped[float] = mapped_column(Float)
    tau_max: Mapped[list[Any]] = mapped_column(JSON)
    defaults_loaded: Mapped[bool] = mapped_column(Boolean, default=False)  # default protocol loaded once
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)


class Task(Base):
    __tablename__ = "tasks"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(16), index=True)  # "path" | "target"
    name: Mapped[str] = mapped_column(String(200))
    spec: Mapped[dict[str, Any]] = mapped_column(JSON)  # SI units, seed inside (device.tasks spec_to_dict)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)

    @property
    def task_spec(self) -> TaskSpec:
        """The stored settings read through device/tasks' rules (`parse_spec`: TaskValidationError naming a
        field for a row this version cannot read)."""
        return parse_spec(self.kind, self.spec)


class Protocol(Base):
    __tablename__ = "protocols"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    # counterbalanced fixed/adaptive blocks (PUT /api/protocols/{id}/blocks; backend/runner/blocks.py)
    counterbalance: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)
    items: Mapped[list[ProtocolTask]] = relationship(
        order_by="ProtocolTask.position", cascade="all, delete-orphan", lazy="selectin"
    )

    @property
    def task_ids(self) -> list[int]:
        return [it.task_id for it in self.items]


class ProtocolTask(Base):
    __tablename__ = "protocol_tasks"
    __table_args__ = (UniqueConstraint("protocol_id", "position"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    protocol_id: Mapped[int] = mapped_column(ForeignKey("protocols.id", ondelete="CASCADE"), index=True)
    position: Mapped[int] = mapped_column(Integer)
    task_id: Mapped[int] = mapped_column(ForeignKey("tasks.id", ondelete="RESTRICT"), index=True)
    # live recognition of this item (PUT /api/protocols/{id}/items/{position}/adaptive): model_id, sp, policy,
    # policy_params, rule, period, calibration; None: the fixed constraint
    adaptive: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)


class Subject(Base):
    """A subject is a code, never a name."""

    __tablename__ = "subjects"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    code: Mapped[str] = mapped_column(String(64), unique=True)
    age_band: Mapped[str | None] = mapped_column(String(32), nullable=True)
    handedness: Mapped[str | None] = mapped_column(String(16), nullable=True)
    notes: Mapped[str | None] = mapped_column(Text, nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Operator(Base):
    __tablename__ = "operators"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(64), unique=True)
    password_hash: Mapped[str] = mapped_column(String(400))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class AuthToken(Base):
    """A signed-in browser: sha256 of the cookie value, its role and (for subjects) its session."""

    __tablename__ = "auth_tokens"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    role: Mapped[str] = mapped_column(String(16))  # "operator" | "subject"
    session_id: Mapped[int | None] = mapped_column(ForeignKey("sessions.id", ondelete="CASCADE"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[datetime] = mapped_column()


class SubjectSession(Base):
    """A subject running a protocol; `position` is the checkpoint {"next_index": k, ...}."""

    __tablename__ = "sessions"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    subject_id: Mapped[int] = mapped_column(ForeignKey("subjects.id", ondelete="RESTRICT"), index=True)
    protocol_id: Mapped[int] = mapped_column(ForeignKey("protocols.id", ondelete="RESTRICT"), index=True)
    token: Mapped[str] = mapped_column(String(64), unique=True)
    status: Mapped[str] = mapped_column(String(16), default="created")
    position: Mapped[dict[str, Any]] = mapped_column(JSON, default=lambda: {"next_index": 0})
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)
    link_expires_at: Mapped[datetime | None] = mapped_column(nullable=True)  # None: created_at + link TTL
    # "fixed-adaptive" | "adaptive-fixed" when the protocol was counterbalanced at creation; None: items once
    block_order: Mapped[str | None] = mapped_column(String(32), nullable=True)


class Cohort(Base):
    __tablename__ = "cohorts"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    params: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    data: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


LIVE_TRIAL_WHERE = text("status = 'running' AND session_id IS NOT NULL")


class Trial(Base):
    """A recorded trial.  A live trial holds a lease (`lease_owner` = the server instance running it,
    `lease_until` renewed by it); a start-up marks "interrupted" only running trials whose lease expired.
    At most one running trial per session: a unique partial index (SQLite and PostgreSQL both have them).
    `quality` is the input-quality record of a mouse trial (backend/runner/input_health.py); `flagged`
    is True when that record carries a flag (such trials stay out of new datasets unless included)."""

    __tablename__ = "trials"
    __table_args__ = (
        Index(
            "ux_trials_live_session",
            "session_id",
            unique=True,
            sqlite_where=LIVE_TRIAL_WHERE,
            postgresql_where=LIVE_TRIAL_WHERE,
        ),
    )
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    task_id: Mapped[int | None] = mapped_column(ForeignKey("tasks.id", ondelete="RESTRICT"), index=True, nullable=True)
    task_kind: Mapped[str] = mapped_column(String(16), index=True)  # snapshot's kind, for filtering
    task_snapshot: Mapped[dict[str, Any]] = mapped_column(JSON)  # {kind, spec, name, workspace}
    subject_id: Mapped[int | None] = mapped_column(
        ForeignKey("subjects.id", ondelete="RESTRICT"), index=True, nullable=True
    )
    session_id: Mapped[int | None] = mapped_column(
        ForeignKey("sessions.id", ondelete="SET NULL"), index=True, nullable=True
    )
    cohort_id: Mapped[int | None] = mapped_column(
        ForeignKey("cohorts.id", ondelete="SET NULL"), index=True, nullable=True
    )
    source: Mapped[str] = mapped_column(String(16), index=True)  # mouse | virtual | device | imported
    status: Mapped[str] = mapped_column(String(16), index=True, default="running")
    started_at: Mapped[datetime] = mapped_column(default=utcnow)
    ended_at: Mapped[datetime | None] = mapped_column(nullable=True)
    m: Mapped[float | None] = mapped_column(Float, nullable=True)  # real-time block, Eq. 2.25-2.29
    q: Mapped[float | None] = mapped_column(Float, nullable=True)
    dt_real: Mapped[float | None] = mapped_column(Float, nullable=True)
    params: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)  # virtual model params, seed, cohort
    n_samples: Mapped[int] = mapped_column(Integer, default=0)
    channels: Mapped[list[Any]] = mapped_column(JSON)  # [[name, unit], ...] as recorded
    lease_owner: Mapped[str | None] = mapped_column(String(64), nullable=True)
    lease_until: Mapped[datetime | None] = mapped_column(nullable=True)
    quality: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    flagged: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())


class SampleChunk(Base):
    """One chunk of a trial's samples: a columnar blob (see backend/db/sample_codec.py for the encoding)."""

    __tablename__ = "samples"
    __table_args__ = (UniqueConstraint("trial_id", "chunk"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    trial_id: Mapped[int] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"))
    chunk: Mapped[int] = mapped_column(Integer)
    n: Mapped[int] = mapped_column(Integer)
    t_first: Mapped[float] = mapped_column(Float)
    encoding: Mapped[str] = mapped_column(String(32))
    data: Mapped[bytes] = mapped_column(LargeBinary)


class TrialAdaptive(Base):
    """The recogniser's per-sample channels of a live adaptive trial (models/replay.py CHANNELS: segment,
    score, decision, scale, p), written by the servo process when the trial ends; `data` is an
    np.savez_compressed archive (encoding "npz"), `meta` the settings it ran with (docs/contracts.md)."""

    __tablename__ = "trial_adaptive"
    trial_id: Mapped[int] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"), primary_key=True)
    n: Mapped[int] = mapped_column(Integer)
    encoding: Mapped[str] = mapped_column(String(32))
    meta: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    data: Mapped[bytes] = mapped_column(LargeBinary)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class SegmentRow(Base):
    __tablename__ = "segments"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    trial_id: Mapped[int] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"), index=True)
    start: Mapped[int] = mapped_column(Integer)
    end: Mapped[int] = mapped_column(Integer)
    t_start: Mapped[float] = mapped_column(Float)
    t_end: Mapped[float] = mapped_column(Float)
    label: Mapped[int | None] = mapped_column(Integer, nullable=True)
    truth: Mapped[int | None] = mapped_column(Integer, nullable=True)
    meta: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    data: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Dataset(Base):
    __tablename__ = "datasets"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    kind: Mapped[str | None] = mapped_column(String(32), nullable=True)
    meta: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    data: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class DatasetSegment(Base):
    __tablename__ = "dataset_segments"
    __table_args__ = (UniqueConstraint("dataset_id", "segment_id"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    dataset_id: Mapped[int] = mapped_column(ForeignKey("datasets.id", ondelete="CASCADE"), index=True)
    segment_id: Mapped[int] = mapped_column(ForeignKey("segments.id", ondelete="CASCADE"), index=True)
    part: Mapped[str] = mapped_column(String(32))  # e.g. "train" | "validation"


class FittedModel(Base):
    __tablename__ = "fitted_models"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    dataset_id: Mapped[int | None] = mapped_column(
        ForeignKey("datasets.id", ondelete="SET NULL"), index=True, nullable=True
    )
    name: Mapped[str] = mapped_column(String(200))
    kind: Mapped[str | None] = mapped_column(String(32), nullable=True)
    meta: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    data: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Evaluation(Base):
    __tablename__ = "evaluations"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    model_id: Mapped[int | None] = mapped_column(
        ForeignKey("fitted_models.id", ondelete="CASCADE"), index=True, nullable=True
    )
    dataset_id: Mapped[int | None] = mapped_column(
        ForeignKey("datasets.id", ondelete="SET NULL"), index=True, nullable=True
    )
    meta: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    data: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Report(Base):
    __tablename__ = "reports"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    evaluation_id: Mapped[int | None] = mapped_column(
        ForeignKey("evaluations.id", ondelete="SET NULL"), index=True, nullable=True
    )
    title: Mapped[str] = mapped_column(String(200))
    meta: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    data: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Sweep(Base):
    """A sweep (`aclab sweep`, POST /api/sweeps): a grid of task and population parameters, one virtual cohort
    plus the analysis chain per point (backend/sweeps.py).  `params`: the grid and settings (SI units);
    `meta`: status, error, report files."""

    __tablename__ = "sweeps"
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    params: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    meta: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class SweepPoint(Base):
    """One grid point of a sweep: its parameters (tube_radius m, stiffness N/m, preset, seed), its cohort,
    status (pending | running | done | failed) and results (figures with intervals, dataset and model ids)."""

    __tablename__ = "sweep_points"
    __table_args__ = (UniqueConstraint("sweep_id", "position"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    sweep_id: Mapped[int] = mapped_column(ForeignKey("sweeps.id", ondelete="CASCADE"), index=True)
    position: Mapped[int] = mapped_column(Integer)
    params: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    cohort_id: Mapped[int | None] = mapped_column(
        ForeignKey("cohorts.id", ondelete="SET NULL"), index=True, nullable=True
    )
    status: Mapped[str] = mapped_column(String(16), default="pending")
    results: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)


class JobRow(Base):
    """A background job of any station (backend/jobs.py, backend/job_store.py): kind, status (queued | running
    | done | failed | cancelled | interrupted), progress, result or error, what it works on (`target`: ids and
    settings, never a URL), the station that runs it (`station`, its name; `owner`, the server process) and
    its heartbeat on the database's clock.  Another station's cancel sets `cancel_by` (its name); the owner
    ends the job.  `created` / `finished`: seconds since the epoch, on the database's clock."""

    __tablename__ = "jobs"
    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    kind: Mapped[str] = mapped_column(String(40), index=True)
    status: Mapped[str] = mapped_column(String(16), index=True, default="queued")
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    message: Mapped[str] = mapped_column(Text, default="")
    result: Mapped[Any | None] = mapped_column(JSON, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    target: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    station: Mapped[str] = mapped_column(String(200))
    owner: Mapped[str] = mapped_column(String(64), index=True)
    cancel_by: Mapped[str | None] = mapped_column(String(200), nullable=True)  # the station that asked to cancel
    created: Mapped[float] = mapped_column(Float, index=True)
    finished: Mapped[float | None] = mapped_column(Float, nullable=True)
    heartbeat_at: Mapped[datetime | None] = mapped_column(nullable=True)


class ReportBlob(Base):
    """The bytes of a report file, stored once however many reports hold it (keyed by their sha256)."""

    __tablename__ = "report_blobs"
    sha256: Mapped[str] = mapped_column(String(64), primary_key=True)
    size: Mapped[int] = mapped_column(Integer)
    data: Mapped[bytes] = mapped_column(LargeBinary)


class ReportFile(Base):
    """One file of a report (index.html, report.pdf, report.zip, csv/…, figures): its name inside the report
    and its bytes (ReportBlob), so every station serves every report (backend/analysis/report_files.py)."""

    __tablename__ = "report_files"
    __table_args__ = (UniqueConstraint("report_id", "name"),)
    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    report_id: Mapped[int] = mapped_column(ForeignKey("reports.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(500))
    media_type: Mapped[str] = mapped_column(String(100))
    sha256: Mapped[str] = mapped_column(ForeignKey("report_blobs.sha256", ondelete="RESTRICT"), index=True)
