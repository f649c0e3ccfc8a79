"""The one follow world: continuous following and the paper's stop-and-go protocol as gymnasium environments.

Everything that runs an episode — `track`, `collect`, DAgger's recordings, the benchmarks,
the videos — builds its world here and runs it through ``rollout``; the scene is assembled
here only, so a new scene object is added in one place.
"""
