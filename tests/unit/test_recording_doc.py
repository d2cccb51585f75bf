"""docs/recording.md's figures are the committed bench output, rendered (bench/render_recording.py)."""

from tests.support import load_script


def test_the_recording_figures_in_the_docs_are_rendered_from_the_committed_bench_output():
    mod = load_script("bench/render_recording.py")
    assert mod.main(["--check"]) == 0, "docs/recording.md is stale: run bench/render_recording.py"
    text = mod.SOURCE.read_text()
    assert "stored" in text and "VACUUM INTO" in text  # the bench's two sections
