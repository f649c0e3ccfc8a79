"""Package data: the robot description files, installed as ``deeptrack_cli.urdf``."""
