"""The nets' training modes (models.nets) without importing torch: "whole" (the thesis: one vector per whole
training segment) or "prefixes" (vectors at prefix lengths too).

DEFAULT_MODE is decided by measurement: `bench/bench_chain.py --mode both` trains the nets both ways on every
cohort of the replicated headline (bench/results/headline.json); the paired whole − prefixes restricted mean
detection latency at Sp 90 %, at held-out operating points, decides it (models.evaluation.verdicts
`nets_mode`); bench/render_readme.py states the decision in docs/results.md and
tests/unit/test_readme_results.py checks that this default is it.
"""

MODES = ("whole", "prefixes")
DEFAULT_MODE = "prefixes"
