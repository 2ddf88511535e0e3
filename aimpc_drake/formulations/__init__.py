"""Optimisation problems as Drake MathematicalPrograms: the ego's joint MIQP, the NV's QCQP and the
imputation QP of the NV's weights (pure: no LeafSystem, no solver choice beyond their own)."""
