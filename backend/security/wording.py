"""People-facing wording of validation errors: what a 422's `msg` says (the pages show it beside the field).

pydantic's own messages leak its internals to the people using the lab ("String should match pattern
'^[A-Za-z0-9][A-Za-z0-9_.\\-]*$'", "Input should be less than or equal to 9223372036854775807").  `people_msg`
rewrites the common error types into short sentences; the machine-readable `type` and `ctx` stay in the body
for clients.  Written by hand: pydantic has no such wording (its messages are for developers).
"""

from __future__ import annotations

from typing import Any

HUGE = 2**31  # a bound this large is a storage limit, not a rule of the lab: say "too large"
PATTERN_WORDS = {  # each `pattern=` of the schemas, in words
    r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$": "may hold only letters, digits, '_', '.' and '-', and starts with a letter or digit",
}


def _num(v: Any) -> str:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return str(int(f)) if f.is_integer() else f"{f:g}"


def _bound(kind: str, ctx: dict) -> str | None:
    words = {"ge": "at least", "gt": "more than", "le": "at most", "lt": "less than"}
    v = ctx.get(kind)
    if v is None:
        return None
    try:
        if abs(float(v)) >= HUGE:
            return "is too large" if kind in ("le", "lt") else "is too small"
    except (TypeError, ValueError):
        pass
    return f"must be {words[kind]} {_num(v)}"


def people_msg(err: dict) -> str:
    """The error's message in words; pydantic's text where no rule applies."""
    kind, ctx, msg = str(err.get("type", "")), err.get("ctx") or {}, str(err.get("msg", ""))
    simple = {
        "missing": "is required",
        "int_parsing": "must be a whole number",
        "int_from_float": "must be a whole number",
        "float_parsing": "must be a number",
        "finite_number": "must be a finite number",
        "bool_parsing": "must be yes or no (true/false)",
        "int_type": "must be a whole number",
        "float_type": "must be a number",
        "string_type": "must be text",
        "list_type": "must be a list",
        "json_invalid": "is not valid JSON",
        "extra_forbidden": "is not a field of this form",
    }
    if kind in simple:
        return simple[kind]
    bounds = {"greater_than_equal": "ge", "greater_than": "gt", "less_than_equal": "le", "less_than": "lt"}
    if kind in bounds:
        return _bound(bounds[kind], ctx) or msg
    if kind == "string_pattern_mismatch":
        return PATTERN_WORDS.get(str(ctx.get("pattern")), "has characters that are not allowed")
    if kind == "string_too_short":
        n = int(ctx.get("min_length", 1))
        return "must not be empty" if n <= 1 else f"must be at least {n} characters"
    if kind == "string_too_long":
        return f"must be at most {ctx.get('max_length')} characters"
    if kind == "too_short":
        return f"needs at least {ctx.get('min_length')} item(s)"
    if kind == "too_long":
        return f"takes at most {ctx.get('max_length')} item(s)"
    if kind in ("literal_error", "enum"):
        return f"must be one of: {ctx.get('expected')}".replace("'", "")
    if kind in ("value_error", "assertion_error") and msg.startswith(("Value error, ", "Assertion failed, ")):
        return msg.split(", ", 1)[1]
    return msg
