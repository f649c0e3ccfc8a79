"""One episode of any policy through an environment: the only loop of the house.

`track` (both modes), `collect` (both modes), DAgger's recordings, the benchmarks and the
videos all run their episodes here. The policy's whole answer is handed to the environment
(``annotate``) before its velocity is stepped, with the boxes it wants drawn (``video_marks``)
and the path it planned (``video_path``), so ``render()`` draws what it read and the stop-and-go
record keeps the class it answered. A privileged policy is handed the environment's ``info``
(the truth); every other policy gets an empty one, so a vision policy cannot read the truth by
mistake.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import gymnasium as gym

StepHook = Callable[[gym.Env, Any], None]


def episode_steps(env: gym.Env, policy, seed: int | None = None, episode: int | None = None,
                  options: dict[str, Any] | None = None) -> Iterator[tuple[gym.Env, Any]]:
    """Run one episode, yielding ``(world, answer)`` at every frame before the answer is stepped,
    and ``(world, None)`` once at the end (``world`` is the unwrapped environment)."""
    options = {**(options or {}), **({} if episode is None else {"episode": episode})}
    observation, info = env.reset(seed=seed, options=options)
    world = env.unwrapped
    policy.context = policy.context.replace(**world.task)  # the episode's set-point
    policy.reset()
    while not world.done:  # a stop-and-go target may be gone from the very first pair
        action = policy.act(observation, info if policy.privileged else {})
        if world.render_mode is None:  # nothing is drawn: the policy is not asked what it would draw
            world.annotate(action)
        else:
            world.annotate(action, policy.video_marks(), policy.video_path())
        yield world, action
        observation, _reward, _terminated, _truncated, info = env.step(action.velocity)
    yield world, None


def rollout(env: gym.Env, policy, seed: int | None = None, episode: int | None = None,
            on_step: StepHook | None = None, options: dict[str, Any] | None = None):
    """Run one episode of ``policy`` in ``env``; ``on_step(world, answer)`` sees every frame (a video
    writer or a recorder hooks in here). Returns the environment's record of the episode."""
    for world, action in episode_steps(env, policy, seed, episode, options):
        if on_step:
            on_step(world, action)
    return env.unwrapped.episode
