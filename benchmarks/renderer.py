"""The follower's frame: PyBullet's CPU renderer against its EGL plugin (Mesa's software rasteriser here).

    python benchmarks/renderer.py                 # ambiguous, tuning seed 1000, 200 frames each
    python benchmarks/renderer.py --world single --frames 500

Times ``getCameraImage`` at the follower's pose of a drawn world's first frame (160x120, as every
continuous run), first with the renderer every run uses (``ER_TINY_RENDERER``), then, in a process of its
own (the plugin can take the process down), with the EGL plugin loaded before the scene is built and
``ER_BULLET_HARDWARE_OPENGL``. Prints ms a frame for each, and for EGL the share of pixels whose body id
agrees with the CPU renderer's (the same picture would agree almost everywhere), or how the process ended.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np


def frame_times(world: str, frames: int, egl: bool) -> dict:
    """ms a frame of one renderer at the first frame of episode 0 of ``world`` (seed 1000), and its body ids."""
    import gymnasium as gym
    import pybullet as p

    import deeptrack_cli  # noqa: F401  (registers the environments)

    if egl:
        import pkgutil

        connect = p.connect

        def connect_with_egl(*args, **kwargs):
            client = connect(*args, **kwargs)
            p.loadPlugin(pkgutil.get_loader("eglRenderer").get_filename(), "_eglRendererPlugin",
                         physicsClientId=client)
            return client

        p.connect = connect_with_egl
    env = gym.make("deeptrack/Follow-v0", world=world).unwrapped
    env.reset(seed=1000, options={"episode": 0})
    camera, pose = env.scene.camera, env.scene.follower.pose()
    config = camera.config
    renderer = p.ER_BULLET_HARDWARE_OPENGL if egl else p.ER_TINY_RENDERER

    def grab():
        return p.getCameraImage(config.width, config.height, camera.view_matrix(pose), camera.projection,
                                renderer=renderer, shadow=0, lightDirection=camera.light_direction,
                                physicsClientId=camera.client)

    grab()
    started = time.perf_counter()
    for _ in range(frames):
        image = grab()
    ms = 1000 * (time.perf_counter() - started) / frames
    return {"ms": ms, "ids": np.asarray(image[4]).reshape(-1).tolist()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="ambiguous")
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--egl-only", action="store_true", help=argparse.SUPPRESS)  # the child process
    args = parser.parse_args()
    if args.egl_only:
        print(json.dumps(frame_times(args.world, args.frames, egl=True)))
        return
    tiny = frame_times(args.world, args.frames, egl=False)
    print(f"CPU renderer (ER_TINY_RENDERER): {tiny['ms']:.2f} ms a frame")
    child = subprocess.run([sys.executable, __file__, "--egl-only", "--world", args.world, "--frames",
                            str(args.frames)], capture_output=True, text=True)
    if child.returncode != 0:
        print(f"EGL plugin: the process ended with code {child.returncode} (a negative code is the signal that "
              f"ended it); its last words: {child.stderr.strip().splitlines()[-1:] or child.stdout.strip()[-200:]}")
        return
    egl = json.loads(child.stdout.strip().splitlines()[-1])
    same = float(np.mean(np.asarray(egl["ids"]) == np.asarray(tiny["ids"])))
    print(f"EGL plugin (ER_BULLET_HARDWARE_OPENGL): {egl['ms']:.2f} ms a frame; body ids agree on {same:.1%} of "
          "the pixels")


if __name__ == "__main__":
    main()
