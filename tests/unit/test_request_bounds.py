"""Issue 24, the API's promises read from the app itself: every list in every request body has a largest
length and every free-form object a largest number of keys (OpenAPI maxItems / maxProperties), every body
model refuses NUL (backend/schemas/common.py Body), every schema of the OpenAPI document is a valid JSON
Schema 2020-12 (OpenAPI 3.1), and every route the docs name exists (docs said /revoke-link for /revoke)."""

from __future__ import annotations

import re

import jsonschema_rs
import pytest
from fastapi.routing import APIRoute
from starlette.routing import Mount

from backend.api.openapi_errors import _routes
from backend.app import create_app
from backend.config import get_settings
from backend.limits import duplicate, max_workers, workers_problem
from backend.schemas.common import Body, nul_path
from tests.support import ROOT


@pytest.fixture(scope="module")
def app():
    return create_app(get_settings())


@pytest.fixture(scope="module")
def spec(app):
    return app.openapi()


def _unbounded(schema: dict, comps: dict, path: str, seen: frozenset = frozenset()) -> list[str]:
    """Paths of the arrays without maxItems and free-form objects without maxProperties under `schema`."""
    if not isinstance(schema, dict):
        return []
    if "$ref" in schema:
        name = schema["$ref"].rsplit("/", 1)[-1]
        return [] if name in seen else _unbounded(comps[name], comps, f"{path}<{name}>", seen | {name})
    out = []
    if schema.get("type") == "array" or "items" in schema or "prefixItems" in schema:
        if "maxItems" not in schema:
            out.append(path)
        out += _unbounded(schema.get("items", {}), comps, path + "[]", seen)
        for i, p in enumerate(schema.get("prefixItems", [])):
            out += _unbounded(p, comps, f"{path}[{i}]", seen)
    extra = schema.get("additionalProperties")
    free = isinstance(extra, dict) or (
        schema.get("type") == "object" and "properties" not in schema and extra is not False
    )
    if free and "maxProperties" not in schema:
        out.append(path + "{}")
    if isinstance(extra, dict):
        out += _unbounded(extra, comps, path + "{*}", seen)
    for k, v in schema.get("properties", {}).items():
        out += _unbounded(v, comps, f"{path}.{k}", seen)
    for key in ("anyOf", "oneOf", "allOf"):
        for x in schema.get(key, []):
            out += _unbounded(x, comps, path, seen)
    return out


def test_every_list_and_object_of_every_request_body_is_bounded(spec):
    comps, found, n_bodies = spec["components"]["schemas"], [], 0
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            for where, schema in [
                *((f"body ({ct})", c["schema"]) for ct, c in op.get("requestBody", {}).get("content", {}).items()),
                *((f"{p['in']}.{p['name']}", p.get("schema", {})) for p in op.get("parameters", [])),
            ]:
                n_bodies += where.startswith("body")
                found += [f"{method.upper()} {path} {x}" for x in _unbounded(schema, comps, where)]
    assert n_bodies >= 25
    assert not found, "unbounded request lists/objects:\n" + "\n".join(found)


def test_the_walk_finds_an_unbounded_list():
    """The check above can fail: a list without maxItems, or a dict without maxProperties, is reported."""
    comps = {"M": {"type": "object", "properties": {"ids": {"type": "array", "items": {"type": "integer"}}}}}
    assert _unbounded({"$ref": "#/components/schemas/M"}, comps, "body") == ["body<M>.ids"]
    assert _unbounded({"type": "object", "additionalProperties": {"type": "number"}}, {}, "b") == ["b{}"]


def test_every_request_body_model_refuses_nul(app):
    models = []
    for _prefix, route in _routes(app.routes):
        if isinstance(route, APIRoute):
            for field in route.dependant.body_params:
                ann = field.field_info.annotation
                for m in getattr(ann, "__args__", None) or (ann,):
                    if isinstance(m, type) and m is not type(None):
                        models.append((route.path, m))
    assert len(models) >= 20
    bad = [f"{p}: {m.__name__}" for p, m in models if not issubclass(m, Body)]
    assert not bad, "request bodies not built on backend.schemas.common.Body:\n" + "\n".join(bad)


def test_nul_path_finds_nul_in_values_and_keys_at_any_depth():
    assert nul_path({"a": [1, {"b": "x\x00"}]}) == ("a", 1, "b")
    assert nul_path({"a\x00": 1}) == ("a\x00",)
    assert nul_path({"a": "\\u0000", "b": [1] * 1000}) is None  # the text backslash-u0000 is no NUL
    deep: list = []
    cur = deep
    for _ in range(5000):  # deeper than the recursion limit: the walk is iterative
        cur.append([])
        cur = cur[0]
    cur.append("\x00")
    assert nul_path({"d": deep}) == ("d", *([0] * 5001))


def test_duplicates_and_worker_bounds():
    assert duplicate([3, 1, 3]) == (0, 2) and duplicate([1, 2]) is None
    assert workers_problem(max_workers()) is None
    assert "at most" in workers_problem(max_workers() + 1) and "at least 1" in workers_problem(0)


def test_every_schema_of_the_openapi_document_is_valid_json_schema_2020_12(spec):
    """OpenAPI 3.1 schemas are JSON Schema 2020-12 (GET /api/trials/{id} declared channels.items.items as a
    tuple schema: now a list of [name, unit] pairs of strings)."""
    assert spec["openapi"].startswith("3.1")
    bad = [name for name, s in spec["components"]["schemas"].items() if not jsonschema_rs.meta.is_valid(s)]
    assert not bad, bad
    channels = spec["components"]["schemas"]["TrialDetail"]["properties"]["channels"]
    assert channels["items"] == {"type": "array", "items": {"type": "string"}, "minItems": 2, "maxItems": 2}


def _route_patterns(app) -> list[re.Pattern]:
    """One pattern per route (a path parameter matches one segment, a mount everything under it)."""
    pats = []
    for prefix, r in _routes(app.routes):
        p = getattr(r, "path", None)
        if p is None:
            continue
        p = p if p.startswith(prefix) else prefix + p
        rx = re.sub(r"\{[^}]+\}", "[^/]+", re.sub(r"\{[^}]+:path\}", ".+", p))
        pats.append(re.compile("^" + rx + ("(/.*)?$" if isinstance(r, Mount) else "/?$")))
    return pats


def _exists(pats: list[re.Pattern], path: str, prefix: bool) -> bool:
    """`path` is a route, or (`prefix`: the docs wrote "path/*") the start of one."""
    return any(p.match(path) or (prefix and p.pattern.startswith("^" + re.escape(path) + "/")) for p in pats)


def test_the_docs_name_only_routes_that_exist(app):
    """A route named in docs/*.md (/api/…, /ws/…, /s/…, /ui/…) is one of the app's ("…/*": the start of one)."""
    pats, bad, n = _route_patterns(app), [], 0
    for f in sorted((ROOT / "docs").rglob("*.md")):
        text = f.read_text()
        for m in re.finditer(r"(?<![\w/.])(/(?:api|ws|s|ui)/[A-Za-z0-9_{}\-/.…:]*[A-Za-z0-9_}])", text):
            n += 1
            probe = re.sub(r"\{[^}]*\}", "x", m.group(1)).replace("…", "x")
            if not _exists(pats, probe, text[m.end() : m.end() + 2] == "/*"):
                bad.append(f"{f.relative_to(ROOT)}: {m.group(1)}")
    assert n >= 20
    assert not bad, "docs name routes that do not exist:\n" + "\n".join(bad)
    assert not _exists(pats, "/api/sessions/1/revoke-link", False)  # the check can fail
    assert _exists(pats, "/api/sessions/1/revoke", False)


def test_docs_state_the_limits_the_code_enforces():
    """docs/security.md names each bound of backend/limits.py with its value ("`MAX_PROTOCOL_ITEMS` = 500")."""
    import backend.limits as limits

    text = (ROOT / "docs" / "security.md").read_text()
    names = [n for n in dir(limits) if n.startswith("MAX_")]
    assert len(names) >= 8
    missing = [f"`{n}` = {getattr(limits, n)}" for n in names if f"`{n}` = {getattr(limits, n)}" not in text]
    assert not missing, missing
