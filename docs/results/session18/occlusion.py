"""How close can a carried cup come to the cube before the table camera stops showing the cube?

Usage: .venv/bin/python docs/results/session18/occlusion.py [LAYOUTS]

Rolls the scripted expert on Cover-and-Stack layouts (seeds 60000...) and, at every step while
the nearest cup is carried, counts the table image's cube-blue pixels beside the cup's xy
distance from the cube. Prints, per layout, the distance at the first step with no cube pixel
(it stays hidden from there on; the expert moves 3-4 cm a step, so the true edge lies up to a
step farther), and the mean over layouts.
"""

import sys
from pathlib import Path

import numpy as np

import hamlet_sim

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "diagnostics"))
from cover_place import blue_pixels  # noqa: E402


def main() -> None:
    layouts = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    env = hamlet_sim.make("CoverAndStack")
    hidden_from = []
    for seed in range(60000, 60000 + layouts):
        obs, _ = env.reset(seed=seed)
        expert = hamlet_sim.make_expert(env, seed=seed)
        w, near = env.unwrapped.world, env.unwrapped.progress["nearest"]
        visible_before = blue_pixels(obs["table"])
        first_hidden = None
        for _ in range(env.unwrapped.step_limit):
            obs, _, terminated, truncated, _ = env.step(expert(obs))
            if w.held == near:
                d = float(np.hypot(*(w.objects[near].xy - w.objects[0].xy)))
                if blue_pixels(obs["table"]) == 0 and first_hidden is None:
                    first_hidden = d
            elif first_hidden is not None or terminated or truncated:
                break
        if first_hidden is not None:
            hidden_from.append(first_hidden)
            print(f"seed {seed}: cube {visible_before} px in view at the start, hidden once the carried cup is {first_hidden:.3f} from it")
    print(f"{len(hidden_from)} layouts: the cube disappears at a mean {np.mean(hidden_from):.3f} "
          f"(min {np.min(hidden_from):.3f}, max {np.max(hidden_from):.3f}) from the carried cup; a cover needs <= 0.03")


if __name__ == "__main__":
    main()
