"""The domain: what the experiment is about (velocities, class tables, placements), below everything else."""
