"""The block orders of the adaptive-vs-fixed study, shared by the live protocol (backend/runner/blocks.py)
and the virtual study (models/adaptive_study.py): plain constants, cheap to import where the server starts."""

ORDERS = ("fixed-adaptive", "adaptive-fixed")
