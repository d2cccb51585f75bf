"""Saved with the hand-written to_dict of commit 8974a31 (before device/json_fields.py); kept so that
tests/unit/test_json_fields.py checks the shared serialiser writes the same JSON text.

    .venv/bin/python -m tests.unit.reference.make_json_fields
"""

import json
from pathlib import Path

from tests.unit.json_fields_objects import objects

out = {name: json.dumps(obj.to_dict()) for name, obj in objects().items()}
Path(__file__).with_name("json_fields_old.json").write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
print({k: len(v) for k, v in out.items()})
