"""The nets' training modes (models.nets) without importing torch: "whole" (the thesis: one vector per whole
training segment) or "prefixes" (vectors at prefix lengths too).

DEFAULT_MODE is decided by measurement: `bench/bench_chain.py --mode both` pairs whole − prefixes t_min over
repeats into bench/results/headline.json; bench/render_readme.py states the decision in the README and
tests/unit/test_readme_results.py checks that this default is it.
"""

MODES = ("whole", "prefixes")
DEFAULT_MODE = "whole"
