"""The Deep-Track network; it knows nothing about training."""
