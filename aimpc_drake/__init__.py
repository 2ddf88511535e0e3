"""aimpc-drake: adaptive interactive mixed-integer MPC for highway merging, on Drake."""

__version__ = "0.1.0"
