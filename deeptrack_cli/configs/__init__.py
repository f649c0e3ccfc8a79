"""One config dataclass per stage; every default of the toolkit lives in these files."""
