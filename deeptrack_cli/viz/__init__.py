"""Pictures: galleries of pairs, curves, confusion matrices, trajectories."""
