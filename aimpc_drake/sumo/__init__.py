"""SUMO co-simulation support: the ramp-merge network (plain files, netconvert) and its geometry.

SUMO (``eclipse-sumo``, ``libsumo``) is the optional extra ``pip install -e ".[sumo]"``.
"""
