"""Training, evaluation and cross-validation of the Deep-Track network."""
