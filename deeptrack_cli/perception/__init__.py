"""What a follower perceives in one frame, in one record every source emits (record.py)."""
