"""Alembic migration environment of the aclab store (a package so that wheels ship it)."""
