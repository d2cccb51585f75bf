"""docs/calibration/ablation.py turns exactly one mechanism off per variant (its fields at the easy preset's
values, every other field novice), and its groups cover every field where novice and easy differ."""

from __future__ import annotations

from dataclasses import fields

from device.virtual.params import EASY, NOVICE
from tests.support import load_script


def _ablation():
    return load_script("docs/calibration/ablation.py")


def test_each_variant_differs_from_novice_in_its_own_fields_only():
    ab = _ablation()
    out = ab.variants()
    assert out[0][1] == NOVICE and len(out) == 1 + len(ab.MECHANISMS) + len(ab.FORMER)
    names = [f.name for f in fields(NOVICE)]
    for (label, pop), (mech, own) in zip(out[1 : 1 + len(ab.MECHANISMS)], ab.MECHANISMS.items()):
        assert mech in label
        changed = {n for n in names if getattr(pop, n) != getattr(NOVICE, n)}
        assert changed and changed <= set(own)  # a field equal in both presets stays as it is
        assert all(getattr(pop, n) == getattr(EASY, n) for n in own)


def test_the_groups_cover_every_field_where_novice_and_easy_differ():
    ab = _ablation()
    differ = {f.name for f in fields(NOVICE) if getattr(NOVICE, f.name) != getattr(EASY, f.name)}
    grouped = [n for own in ab.MECHANISMS.values() for n in own]
    assert len(grouped) == len(set(grouped))  # no field in two groups
    assert differ == set(grouped) & differ and differ <= set(grouped)


def test_the_former_settings_differ_from_novice_in_their_fields_only():
    ab = _ablation()
    tail = ab.variants()[1 + len(ab.MECHANISMS) :]
    assert [label for label, _ in tail] == list(ab.FORMER)
    for (_, pop), values in zip(tail, ab.FORMER.values()):
        changed = {f.name for f in fields(NOVICE) if getattr(pop, f.name) != getattr(NOVICE, f.name)}
        assert changed == set(values) and all(getattr(pop, k) == v for k, v in values.items())
