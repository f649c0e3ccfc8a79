"""The modes of `track`: what differs between them, each one class the session asks (base.py)."""
