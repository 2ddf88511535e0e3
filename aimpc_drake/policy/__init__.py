"""Pure decision functions of the ego controller (no LeafSystem): references, fallback, stop."""
