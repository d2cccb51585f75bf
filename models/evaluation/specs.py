"""Recogniser specs: a registry name with an optional net mode, "stnn" or "stnn:prefixes"; its display name is
the thesis's spelling with the mode in brackets when one is given ("StNN (prefixes)")."""

from __future__ import annotations

from models.net_modes import DEFAULT_MODE

NETS = ("stnn", "spnn")


def spec_name(spec: str) -> str:
    """Return the display name of a classifier spec: thesis spelling, mode in brackets.

    Parameters
    ----------
    spec : str
        Registry name with an optional net mode, e.g. "stnn" or "stnn:prefixes".

    Returns
    -------
    str
        E.g. "StNN (prefixes)".
    """
    from models.thesis import display_name

    name, _, mode = spec.partition(":")
    return display_name(name) + (f" ({mode})" if mode else "")


def make_classifier(spec: str, seed: int, default_mode: str = DEFAULT_MODE):
    """Create an unfitted classifier from a spec (models.registry).

    Parameters
    ----------
    spec : str
        Registry name with an optional net mode, "name[:mode]".
    seed : int
        Initialisation seed (not passed to the two baselines).
    default_mode : str, optional
        Net mode when the spec gives none (StNN/SpNN only).

    Returns
    -------
    Classifier
        The new classifier.
    """
    from models.registry import create

    name, _, mode = spec.partition(":")
    params: dict[str, object] = {} if name in ("baseline", "contact_time") else {"seed": int(seed)}
    if name in NETS:
        params["mode"] = mode or default_mode
    return create(name, **params)
