"""Drake LeafSystems: plants, the ego's controllers, the NV's QCQP controller, the estimator."""
