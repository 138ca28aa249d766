"""Cover-and-Stack: the cube's offset from a carried cup, read from the backbone, split by
whether either camera still shows the cube.

Usage: .venv/bin/python docs/results/session18/carry_readout.py CHECKPOINT_DIR [LAYOUTS] [BACK,…]

scene_probe.py's near set with PROBE_NEAR_SLOT=0 PROBE_NEAR_GRIP=closed (one carrying frame
per layout, seeds 60000...), ridge fits from the moment outputs alone and with the moments of
the frames BACK steps earlier (default 16,32,48: the built-in model's memory spacing), fitted on 80 %; the held-out mean absolute error is
reported separately for the frames where the cube still has pixels in the table or wrist image
and those where the carried cup hides it from both (cover_place.py's blue-pixel count).
"""

import importlib.util
import json
import sys
from pathlib import Path

import hamlet_sim
import numpy as np

HERE = Path(__file__).resolve().parent
DIAGNOSTICS = HERE.parent / "diagnostics"
sys.path.insert(0, str(DIAGNOSTICS))
spec = importlib.util.spec_from_file_location("scene_probe", DIAGNOSTICS / "scene_probe.py")
probe = importlib.util.module_from_spec(spec)
spec.loader.exec_module(probe)
from cover_place import blue_pixels  # noqa: E402


def main() -> None:
    ckpt = Path(sys.argv[1])
    probe.NEAR_LAYOUTS = int(sys.argv[2]) if len(sys.argv) > 2 else 3000
    probe.NEAR_SLOT, probe.NEAR_GRIP, probe.NEAR_HISTORY = 0, "closed", [
        int(b) for b in (sys.argv[3] if len(sys.argv) > 3 else "16,32,48").split(",")]
    weights = {k: v.astype(np.float64) for k, v in probe.load_safetensors(ckpt / "model.safetensors").items()}
    cfg = json.loads((ckpt / "config.json").read_text())
    vocab = json.loads((ckpt / "tokenizer.json").read_text())["model"]["vocab"]
    ids = probe.instruction_ids(hamlet_sim.make("CoverAndStack").unwrapped.instruction, vocab)
    n_m = cfg["hamlet"]["moment_tokens"]

    def moments(images):
        return np.array([probe.reference.forward(weights, cfg, img[None], ids)[0][-n_m:].reshape(-1) for img in images])

    images, offset, past = probe.near_frames("CoverAndStack")
    visible = np.array([
        sum(blue_pixels(np.rint(view * 255).astype(np.uint8)) for view in img) > 0 for img in images
    ])
    distance = np.hypot(*offset.T)
    print(f"{len(images)} carrying frames within {probe.NEAR} of the cube: the cube is in neither camera in "
          f"{(~visible).mean() * 100:.0f} % (median distance {np.median(distance[~visible]):.3f}; "
          f"in view: {np.median(distance[visible]) if visible.any() else float('nan'):.3f})")
    now = moments(images)
    history = np.concatenate([now] + [moments(back) for back in past], axis=1)
    fit = int(0.8 * len(images))
    with_past = "moments now, " + ", ".join(f"-{b}" for b in probe.NEAR_HISTORY)
    for name, feats in (("moments now", now), (with_past, history)):
        err, test = probe.ridge_errors(feats, offset, train=fit)
        for label, keep in (("cube in view", visible[test]), ("cube hidden", ~visible[test])):
            if not keep.any():
                print(f"{name:28s} {label:13s} n=   0")
                continue
            e, o = err[keep], offset[test][keep]
            spread = np.abs(o - offset[:fit].mean(0)).mean(0)
            print(f"{name:28s} {label:13s} n={keep.sum():4d}  MAE dx {e[:, 0].mean():.3f} dy {e[:, 1].mean():.3f}"
                  f"  (spread {spread[0]:.3f}, {spread[1]:.3f}; distance median {np.median(np.hypot(*o.T)):.3f})")


if __name__ == "__main__":
    main()
