"""Figures of runs (matplotlib)."""
