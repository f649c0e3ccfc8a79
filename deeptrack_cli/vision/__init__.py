"""Finding the robot in an image with no learning: what the visual servo and the baseline read."""
