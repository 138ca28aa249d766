"""docs/results/diagnostics/scene_probe.py: the ridge readout and the near-field frame set.

Its numbers say how precisely a backbone tells where things are. They mean that only if the
held-out error of the ridge fit is small for a target that is a linear function of the
features and near the spread for one that is not, and if every frame of the near-field set
really has the open gripper near the object it is about, with the offset measured from the
simulator's own positions.
"""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def probe(diagnostic):
    return diagnostic("scene_probe")


def test_ridge_reads_a_linear_target_and_not_noise(probe) -> None:
    rng = np.random.default_rng(0)
    features = rng.normal(size=(600, 20))
    linear = features @ rng.normal(size=(20, 2)) + 0.5
    noise = rng.normal(size=(600, 2))
    assert probe.ridge_mae(features, linear, train=500).max() < 0.05
    spread = np.abs(noise[500:] - noise[:500].mean(0)).mean(0)
    # no information: the held-out error is at least the spread's (minus a little overfitting luck)
    assert (probe.ridge_mae(features, noise, train=500) > 0.9 * spread).all()


def test_ridge_fits_only_on_the_kept_training_frames(probe) -> None:
    rng = np.random.default_rng(1)
    features = rng.normal(size=(400, 5))
    target = features @ np.array([[1.0], [2.0], [0.0], [0.0], [-1.0]])
    keep = np.ones(400, bool)
    target[:100] += 50.0  # corrupted training frames, excluded below
    keep[:100] = False
    assert probe.ridge_mae(features, target, keep=keep, train=300)[0] < 0.05
    assert probe.ridge_mae(features, target, train=300)[0] > 1.0


def test_near_frames_are_near_the_slot_with_the_gripper_open(probe, monkeypatch) -> None:
    import hamlet_sim

    monkeypatch.setattr(probe, "NEAR_LAYOUTS", 6)
    monkeypatch.setattr(probe, "NEAR_SLOT", 1)
    images, offsets, past, grips = probe.near_frames("CoverAndStack")
    assert past == []  # no PROBE_NEAR_HISTORY
    assert 1 <= len(images) <= 6 and offsets.shape == (len(images), 2) and grips.shape == offsets.shape
    for img in images:
        assert img.shape == (2, 64, 64, 3) and 0.0 <= img.min() and img.max() <= 1.0
    dist = np.abs(offsets).max(1)
    assert (dist < probe.NEAR).all() and (dist > probe.ON_IT).all()

    # the offsets are the nearest cup's position minus the gripper's, as the simulator has them:
    # replay the first layout that qualified and find a frame with exactly that offset
    env = hamlet_sim.make("CoverAndStack")
    for s in range(6):
        obs, _ = env.reset(seed=60000 + s)
        expert = hamlet_sim.make_expert(env, seed=60000 + s)
        world, near_cup = env.unwrapped.world, env.unwrapped.progress["nearest"]
        seen = []
        for _ in range(150):
            grip = np.asarray(obs["state"][:2], np.float64)
            seen.append((world.objects[near_cup].xy - grip, grip))
            obs, _, terminated, truncated, _ = env.step(expert(obs))
            if terminated or truncated:
                break
        matches = [g for o, g in seen if np.allclose(offsets[0], o, atol=1e-5)]
        if matches:
            # and the gripper position returned beside it is that frame's state
            assert any(np.allclose(grips[0], g, atol=1e-5) for g in matches)
            return
    pytest.fail("the first near-field offset matches no frame of the layouts it was drawn from")


def test_near_history_is_clamped_at_the_episode_start(probe, monkeypatch) -> None:
    import hamlet_sim

    monkeypatch.setattr(probe, "NEAR_LAYOUTS", 4)
    monkeypatch.setattr(probe, "NEAR_SLOT", 0)
    monkeypatch.setattr(probe, "NEAR_GRIP", "closed")
    monkeypatch.setattr(probe, "NEAR_HISTORY", [1, 10_000])
    images, offsets, past, _ = probe.near_frames("CoverAndStack")
    assert len(images) >= 1 and [len(p) for p in past] == [len(images)] * 2
    env = hamlet_sim.make("CoverAndStack")
    starts = []
    for s in range(4):
        obs, _ = env.reset(seed=60000 + s)
        starts.append(np.stack([obs["table"], obs["wrist"]]) / 255.0)
    # 10,000 steps back is before any episode's start: every such frame is a layout's first one
    for img in past[1]:
        assert any(np.array_equal(img, s) for s in starts)
    # one step back is not: a carrying frame is never an episode's first
    assert not any(np.array_equal(img, s) for img in past[0] for s in starts)


def test_random_frames_flag_the_covered_cube_and_the_clear_phase_has_none(probe, monkeypatch) -> None:
    monkeypatch.setattr(probe, "LAYOUTS", 12)
    _, targets, _, covered = probe.frames("CoverAndStack")
    assert covered.dtype == bool and len(covered) == len(targets) == 12
    # stopped anywhere in the first 150 steps of ~110-step episodes, most frames are past the cover
    assert covered.sum() >= 3
    monkeypatch.setattr(probe, "PHASE", "clear")
    images, targets, _, covered = probe.frames("CoverAndStack")
    assert len(images) == 12 and not covered.any()
    # before the first grasp the fingers are open (the state's last entry is the opening)
    assert (targets[:, -1] > probe.OPEN).all()
