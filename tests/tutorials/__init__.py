"""The tutorials under tutorials/ as tests."""
