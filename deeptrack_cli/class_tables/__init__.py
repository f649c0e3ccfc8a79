"""Package data: the shipped class tables (``NAME.txt``, one 'v, w' a line), read by ``domain/classes.py``."""
