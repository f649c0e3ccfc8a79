"""The follower law and the filter a follower drives it through: what to command, given an estimate of the target."""
