"""backend.analysis.progress.scaled: a part of a job reports into its span of the whole job's progress."""

from backend.analysis.progress import scaled


def test_scaled_maps_the_fraction_into_its_span_and_prefixes_the_message():
    seen = []
    part = scaled(lambda f, m: seen.append((f, m)), 0.5, 0.25, prefix="point 2: ")
    part(0.0, "cohort")
    part(1.0)  # the message is optional, as for a job's own progress
    assert seen == [(0.5, "point 2: cohort"), (0.75, "point 2: ")]
