"""Analysis persistence and jobs: segments and datasets in the store (segments_store, datasets_store),
training and evaluation jobs (training, evaluation_store, reports)."""
