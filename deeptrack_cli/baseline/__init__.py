"""A baseline without learning: the target's velocity from its detected pose in I1 and I2 (docs/protocol.md §14)."""
