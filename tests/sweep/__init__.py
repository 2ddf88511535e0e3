"""Tests of aimpc_drake.sweep and aimpc sweep."""
