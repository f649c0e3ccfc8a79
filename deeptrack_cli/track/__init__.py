"""The closed loop: the follower drives what a policy reads from its two frames."""
