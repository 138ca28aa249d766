"""hamlet_sim.render: expert GIFs, and policy rollouts over gRPC (against the in-process fake)."""

from __future__ import annotations

from pathlib import Path

from PIL import Image

from hamlet_sim.render import main


def test_expert_gif(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "cover.gif"
    assert main(["--task", "CoverAndStack", "--seed", "0", "--out", str(out), "--scale", "2", "--stride", "3"]) == 0
    assert "success=True" in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.size == (2 * 64 * 2 + 2, 2 * 64 + 14)
        assert im.n_frames > 20


def test_policy_gif_executes_whole_chunks(tmp_path: Path, fake_server) -> None:  # noqa: ANN001
    out = tmp_path / "policy.gif"
    argv = ["--task", "SwapCubes", "--seed", "1", "--out", str(out), "--policy", fake_server.target]
    assert main([*argv, "--step-limit", "40"]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 41  # the reset frame + 40 steps
    # 40 steps at 16 actions a call: three calls (steps 0, 1, 2), then the episode is ended
    assert fake_server.service.steps_seen() == [0, 1, 2]
    assert len(fake_server.service.ended) == 1
