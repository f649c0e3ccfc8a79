"""The domain every layer shares: the velocity class tables, `v, w` line parsing, the placements of positions."""
