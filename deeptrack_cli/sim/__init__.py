"""PyBullet simulation: the TurtleBot-2 robots, the arena and the follower's camera."""
