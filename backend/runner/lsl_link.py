"""Parent side of the LSL outlet (docs/interchange.md "Live to LSL"): the job's "lsl" description and
liblsl's configuration file.

ACLAB_LSL=1 turns the outlet on (default off).  ACLAB_LSL_SCOPE sets how far LSL's stream discovery
reaches: "machine" (default: loopback only — nothing leaves this computer), "link" or "site" (the lab's
network: LabRecorder on another machine finds the streams).  aclab writes the matching liblsl
configuration (`[multicast] ResolveScope`, IPv6 off) to <data dir>/lsl_api.cfg and points the servo
server's liblsl at it — unless LSLAPICFG is set already, which then wins.
"""

from __future__ import annotations

from pathlib import Path

from backend.config import export_env

CONFIG = """; written by aclab (backend/runner/lsl_link.py) from ACLAB_LSL_SCOPE
[ports]
IPv6 = disable
[multicast]
ResolveScope = {scope}
{machine}
[log]
level = -2
"""


def config_file(data_dir: Path, scope: str, own: str | None = None) -> str:
    """The liblsl configuration for `scope` (its path), or the user's own (`own`: LSLAPICFG)."""
    if own:
        return own
    path = Path(data_dir) / "lsl_api.cfg"
    machine = "MachineAddresses = {127.0.0.1}" if scope == "machine" else ""
    text = CONFIG.format(scope=scope, machine=machine)
    if not path.exists() or path.read_text() != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return str(path)


def configure(settings) -> str:
    """Point this process's liblsl at the configuration (before its first call; the servo processes need
    none: they only forward chunks to the server, which owns the outlets)."""
    path = config_file(settings.data_dir, settings.lsl_scope, settings.lsl_api_cfg)
    export_env("LSLAPICFG", path)
    return path


def job(settings) -> dict | None:
    """The "lsl" entry of a trial's servo job: forward the chunks (None when ACLAB_LSL is off)."""
    return {"forward": True} if settings.lsl else None


def cohort_job(settings) -> dict | None:
    """The `lsl` argument of a virtual cohort job (None when ACLAB_LSL is off): where liblsl's
    configuration is and the server's port (the streams' source id)."""
    if not settings.lsl:
        return None
    return {
        "config": config_file(settings.data_dir, settings.lsl_scope, settings.lsl_api_cfg),
        "port": settings.port,
    }
