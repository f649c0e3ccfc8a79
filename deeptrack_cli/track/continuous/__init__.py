"""Continuous following: both robots move at once; the follower sees and acts at camera rate."""
