"""docs/results/average_checkpoints.py: the script that makes the built-in model's weights.

Tiny hand-made checkpoints; the expected means are written out with NumPy here, in f64, and
compared after the script's f16 rounding."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import load_file, save_file

SCRIPT = Path(__file__).resolve().parents[3] / "docs" / "results" / "average_checkpoints.py"
spec = importlib.util.spec_from_file_location("average_checkpoints", SCRIPT)
avg = importlib.util.module_from_spec(spec)
spec.loader.exec_module(avg)


def make_checkpoint(root: Path, name: str, tensors: dict[str, np.ndarray], stats: dict | None = None) -> Path:
    d = root / name
    d.mkdir()
    save_file({k: v.astype(np.float16) for k, v in tensors.items()}, d / "model.safetensors")
    (d / "config.json").write_text(json.dumps({"name": name}))
    (d / "stats.json").write_text(json.dumps(stats or {"state_mean": [0.0]}))
    (d / "tokenizer.json").write_text("{}")
    return d


@pytest.fixture
def three(tmp_path):
    rng = np.random.default_rng(7)
    weights = [{"w": rng.normal(size=(3, 4)), "b": rng.normal(size=5)} for _ in range(3)]
    dirs = [make_checkpoint(tmp_path, f"c{i}", w) for i, w in enumerate(weights)]
    # What the script sees: the f16 values it reads back.
    exact = [{k: v.astype(np.float16).astype(np.float64) for k, v in w.items()} for w in weights]
    return dirs, exact


def test_uniform_mean_of_three(tmp_path, three):
    dirs, exact = three
    out = tmp_path / "out"
    assert avg.main([*map(str, dirs), str(out)]) == 0
    got = load_file(out / "model.safetensors")
    for name in ("w", "b"):
        assert got[name].dtype == np.float16
        want = (exact[0][name] + exact[1][name] + exact[2][name]) / 3
        np.testing.assert_allclose(got[name].astype(np.float64), want, rtol=1e-3, atol=1e-3)
    # The first checkpoint decides how the result is served.
    assert json.loads((out / "config.json").read_text()) == {"name": "c0"}


def test_weights_shift_the_mean(tmp_path, three):
    dirs, exact = three
    out = tmp_path / "out"
    assert avg.main([str(dirs[0]), str(dirs[1]), str(out), "--weights", "0.75,0.25"]) == 0
    got = load_file(out / "model.safetensors")["w"].astype(np.float64)
    want = 0.75 * exact[0]["w"] + 0.25 * exact[1]["w"]
    np.testing.assert_allclose(got, want, rtol=1e-3, atol=1e-3)
    plain = 0.5 * exact[0]["w"] + 0.5 * exact[1]["w"]
    assert np.abs(got - plain).max() > 0.01


def test_two_way_mean_is_half_the_sum_exactly(tmp_path, three):
    # Session 16's model was written as (a + b) / 2 in f32; the weighted sum must give the same bytes.
    dirs, _ = three
    out = tmp_path / "out"
    assert avg.main([str(dirs[0]), str(dirs[1]), str(out)]) == 0
    a, b = (load_file(d / "model.safetensors")["w"].astype(np.float32) for d in dirs[:2])
    assert np.array_equal(load_file(out / "model.safetensors")["w"], ((a + b) / 2).astype(np.float16))


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--weights", "0.5,0.6"], "sum to"),
        (["--weights", "1"], "1 numbers for 2 checkpoints"),
        (["--weights", "a,b"], "comma-separated numbers"),
        (["--weights", "1.5,-0.5"], "must be >= 0 (--extrapolate allows"),
        (["--weights", "nan,1", "--extrapolate"], "must be finite"),
        (["--weights", "2,-0.5", "--extrapolate"], "sum to"),
    ],
)
def test_bad_weights_are_refused(tmp_path, three, capsys, extra, message):
    dirs, _ = three
    assert avg.main([str(dirs[0]), str(dirs[1]), str(tmp_path / "out"), *extra]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_extrapolate_takes_a_two_way_mean_apart(tmp_path, three):
    # SOUP = (A + B) / 2 stored in f16; 2 * SOUP - A gives B back up to two f16 roundings.
    dirs, exact = three
    soup, back = tmp_path / "soup", tmp_path / "back"
    assert avg.main([str(dirs[0]), str(dirs[1]), str(soup)]) == 0
    assert avg.main([str(soup), str(dirs[0]), str(back), "--weights", "2,-1", "--extrapolate"]) == 0
    got = load_file(back / "model.safetensors")
    for name in ("w", "b"):
        np.testing.assert_allclose(got[name].astype(np.float64), exact[1][name], rtol=2e-3, atol=2e-3)
        # and it is not A, nor the soup
        assert np.abs(got[name].astype(np.float64) - exact[0][name]).max() > 0.05


def test_mismatched_checkpoints_are_refused(tmp_path, capsys):
    a = make_checkpoint(tmp_path, "a", {"w": np.zeros((2, 2))})
    shape = make_checkpoint(tmp_path, "shape", {"w": np.zeros((2, 3))})
    names = make_checkpoint(tmp_path, "names", {"v": np.zeros((2, 2))})
    stats = make_checkpoint(tmp_path, "stats", {"w": np.zeros((2, 2))}, stats={"state_mean": [1.0]})
    cases = [(shape, "shape (2, 2)"), (names, "hold different tensors"), (stats, "normalized differently")]
    for other, message in cases:
        assert avg.main([str(a), str(other), str(tmp_path / "out")]) == 2
        assert message in capsys.readouterr().err
    (a / "tokenizer.json").unlink()
    assert avg.main([str(a), str(shape), str(tmp_path / "out")]) == 2
    assert "it has no tokenizer.json" in capsys.readouterr().err
    assert avg.main([str(shape), str(tmp_path / "out")]) == 2
    assert "at least two checkpoints" in capsys.readouterr().err


def test_out_may_not_be_an_input(tmp_path, three, capsys):
    dirs, _ = three
    before = (dirs[1] / "model.safetensors").read_bytes()
    assert avg.main([str(dirs[0]), str(dirs[1]), str(dirs[1])]) == 2
    assert "is one of the checkpoints being averaged" in capsys.readouterr().err
    assert (dirs[1] / "model.safetensors").read_bytes() == before


def test_drop_leaves_out_a_training_only_readout(tmp_path, three, capsys):
    dirs, exact = three
    # A run trained with --memory-probe holds a read-out the other run lacks.
    probed = make_checkpoint(
        tmp_path, "probed", {"w": exact[1]["w"], "b": exact[1]["b"], "memory_probe.weight": np.ones((2, 2))}
    )
    out = tmp_path / "out"
    assert avg.main([str(dirs[0]), str(probed), str(out)]) == 2
    assert "memory_probe.weight" in capsys.readouterr().err
    assert avg.main([str(dirs[0]), str(probed), str(out), "--drop", "memory_probe."]) == 0
    assert "1 left out by --drop" in capsys.readouterr().out
    got = load_file(out / "model.safetensors")
    assert sorted(got) == ["b", "w"]
    want = (exact[0]["w"] + exact[1]["w"]) / 2
    np.testing.assert_allclose(got["w"].astype(np.float64), want, rtol=1e-3, atol=1e-3)
