"""Open data in and out: the Parquet trial file, study export and import (docs/interchange.md)."""
