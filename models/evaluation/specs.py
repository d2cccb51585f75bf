"""Recogniser specs: a registry name with an optional variant — a net mode ("stnn:prefixes"), prefix boosting's
feature set ("pboost:device") or the sequential HMM's statistic ("hmm_sprt:cusum"); its display name is the
thesis's spelling with the variant in brackets when one is given ("StNN (prefixes)", "PBoost (device)")."""

from __future__ import annotations

from models.net_modes import DEFAULT_MODE

NETS = ("stnn", "spnn")
VARIANTS = {"pboost": "feature_set", "hmm_sprt": "statistic"}  # the hyper-parameter a spec's variant sets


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
        Registry name with an optional variant, "name[:variant]" (net mode, feature set or statistic).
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
    params: dict[str, object] = {} if name in ("baseline", "contact_time", "hmm_sprt") else {"seed": int(seed)}
    if name in NETS:
        params["mode"] = mode or default_mode
    elif name in VARIANTS and mode:
        params[VARIANTS[name]] = mode
    if name == "hmm_sprt":  # its seed is the HMMs'
        params["hmm"] = {"seed": int(seed)}
    return create(name, **params)
