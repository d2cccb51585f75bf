"""Settings of online recognition shared by models/online.py, models/intent_probability.py and the `aclab
replay` parser (plain constants: cheap to import where a parser is built)."""

DECISION_PERIOD = 35  # samples (35 ms at 1 kHz) between decision instants: the evaluation grid step
RULES = ("revert", "latch")  # decision rules: score > Γ now / running max > Γ (latched until the segment ends)
CALIBRATION_METHODS = ("isotonic", "platt")  # p(score) for the modulate policy
