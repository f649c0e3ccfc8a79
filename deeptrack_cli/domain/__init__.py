"""The domain every layer shares: the velocity class tables and how a velocity is drawn, `v, w` line parsing,
the placements of positions."""
