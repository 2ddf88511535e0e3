"""Seeing a run: figures (matplotlib), diagram rendering, animations, Meshcat, progress."""
