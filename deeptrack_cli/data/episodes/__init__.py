"""Continuous datasets: episodes of the continuous world, one frame per camera tick."""
