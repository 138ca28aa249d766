//! The Rust reader against the Python simulator's recorder (`clients/python/hamlet_sim/record.py`):
//! what one side writes, the other reads, with the same statistics. Skipped (with a note) where
//! `python3` with numpy and pyarrow is not available.

use std::path::Path;
use std::process::Command;

use hamlet::data::{compute_stats, FrameRef, LeRobotDataset, MultiDataset, SampleConfig};
use hamlet::model::PolicyConfig;

fn python_ok(clients: &Path) -> bool {
    Command::new("python3")
        .args(["-c", "import numpy, pyarrow, hamlet_sim"])
        .current_dir(clients)
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn reads_a_recorded_dataset() {
    let clients = Path::new(env!("CARGO_MANIFEST_DIR")).join("clients/python");
    if !python_ok(&clients) {
        // `tests/run-all.sh` sets HAMLET_REQUIRE_PYTHON=1: there this is a failure, not a skip.
        assert!(
            std::env::var_os("HAMLET_REQUIRE_PYTHON").is_none(),
            "python3 with numpy, pyarrow and hamlet_sim is not available, and HAMLET_REQUIRE_PYTHON is set"
        );
        eprintln!("skipped: python3 with numpy, pyarrow and hamlet_sim is not available");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("pnp_twice");
    let status = Command::new("python3")
        .args([
            "-m",
            "hamlet_sim.record",
            "--task",
            "PickPlaceTwice",
            "--episodes",
            "2",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .current_dir(&clients)
        .status()
        .unwrap();
    assert!(status.success(), "the recorder failed: {status}");

    let d = LeRobotDataset::open(&out).unwrap();
    let cfg = PolicyConfig::tiny();
    assert_eq!(d.episodes().len(), 2);
    assert_eq!(
        (d.state_dim(), d.action_dim()),
        (cfg.embodiment.state_dim, cfg.embodiment.action_dim)
    );
    let instruction = d.instruction(0, 0).to_string();
    assert!(
        cfg.embodiment.instructions.contains(&instruction),
        "{instruction:?} is not a simulator instruction"
    );

    // the recorder's per-episode statistics agree with ours
    let text = std::fs::read_to_string(out.join("meta/episodes_stats.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    let ours = compute_stats(std::slice::from_ref(&d)).unwrap();
    let ep0 = hamlet::data::feature_stats(
        (0..d.episodes()[0].len()).map(|f| d.episodes()[0].state(f)),
        d.state_dim(),
    );
    for (i, m) in first["stats"]["observation.state"]["mean"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        assert!(
            (m.as_f64().unwrap() as f32 - ep0.mean[i]).abs() < 1e-4,
            "state mean {i}"
        );
    }
    assert_eq!(ours.state.mean.len(), 4);

    let m = MultiDataset::new(vec![d], SampleConfig::from_policy(&cfg)).unwrap();
    let last = m.datasets()[0].episodes()[1].len() - 1;
    let s = m
        .sample(FrameRef {
            dataset: 0,
            episode: 1,
            frame: last,
        })
        .unwrap();
    assert_eq!(s.images.len(), 4);
    assert_eq!(s.images[3][0].dimensions(), (64, 64));
    assert_eq!(s.action_is_pad.iter().filter(|p| **p).count(), 15);
    assert!(!m.tcl_anchors().is_empty());
}
