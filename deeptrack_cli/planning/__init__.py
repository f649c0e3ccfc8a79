"""The receding-horizon planner every follower drives by: commands sampled, rolled out, scored (planner.py)."""
