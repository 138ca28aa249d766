//! The model against golden fixtures from the independent NumPy implementation
//! (`tests/fixtures/make_golden.py`), through the same code path as `hamlet model check-parity`.

use std::collections::HashMap;
use std::path::PathBuf;

use candle_core::Tensor;
use hamlet::model::checkpoint::Checkpoint;
use hamlet::model::parity::{check_parity, read_reference, DEFAULT_TOLERANCE};

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/golden")
}

fn load() -> (Checkpoint, HashMap<String, Tensor>) {
    load_from(golden_dir())
}

fn load_from(dir: PathBuf) -> (Checkpoint, HashMap<String, Tensor>) {
    let ckpt = Checkpoint::load(&dir).expect("golden checkpoint loads");
    let reference = read_reference(&dir.join("reference.safetensors")).expect("reference loads");
    (ckpt, reference)
}

#[test]
fn every_component_matches_the_numpy_reference() {
    let (ckpt, reference) = load();
    let reports = check_parity(&ckpt, &reference, DEFAULT_TOLERANCE).unwrap();
    let names: Vec<&str> = reports.iter().map(|r| r.component).collect();
    assert_eq!(names, ["memory", "action_head", "backbone"]);
    for r in &reports {
        assert!(
            r.passed,
            "{} differs from the NumPy reference: {r:?}",
            r.component
        );
        assert!(r.max_abs_error.is_finite());
    }
}

#[test]
fn a_perturbed_reference_fails() {
    let (ckpt, mut reference) = load();
    for name in ["memory.output", "action_head.output", "backbone.output"] {
        let t = &reference[name];
        // One element off by 1e-3 of the tensor's scale: ten times the tolerance.
        let mut values: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
        let scale = values.iter().fold(0f32, |m, v| m.max(v.abs()));
        let middle = values.len() / 2;
        values[middle] += 1e-3 * scale;
        let perturbed = Tensor::from_vec(values, t.dims(), t.device()).unwrap();
        reference.insert(name.to_string(), perturbed);
    }
    let reports = check_parity(&ckpt, &reference, DEFAULT_TOLERANCE).unwrap();
    assert_eq!(reports.len(), 3);
    for r in &reports {
        assert!(
            !r.passed,
            "{} should fail against a perturbed reference: {r:?}",
            r.component
        );
        assert!(r.max_rel_error > 5e-4 && r.max_rel_error < 2e-3, "{r:?}");
    }
}

#[test]
fn a_reference_with_only_the_memory_module_checks_just_that() {
    let (ckpt, reference) = load();
    let only: HashMap<String, Tensor> = reference
        .into_iter()
        .filter(|(k, _)| k.starts_with("memory."))
        .collect();
    let reports = check_parity(&ckpt, &only, DEFAULT_TOLERANCE).unwrap();
    assert_eq!(reports.len(), 1);
    assert!(reports[0].passed);
}

#[test]
fn an_incomplete_reference_names_the_missing_tensor() {
    let (ckpt, mut reference) = load();
    reference.remove("action_head.input.noise");
    let err = check_parity(&ckpt, &reference, DEFAULT_TOLERANCE)
        .unwrap_err()
        .to_string();
    assert!(err.contains("action_head.input.noise"), "{err}");
}

#[test]
fn a_tower_with_a_token_merge_matches_the_numpy_reference() {
    // golden-merge/: patch 4 on 32² views (8×8 patches) merged 2×2 into 16 tokens per view.
    let (ckpt, reference) =
        load_from(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/golden-merge"));
    assert_eq!(ckpt.config.vision.token_merge, 2);
    let reports = check_parity(&ckpt, &reference, DEFAULT_TOLERANCE).unwrap();
    assert_eq!(reports.len(), 1);
    assert_eq!(reports[0].component, "backbone");
    assert!(reports[0].passed, "{:?}", reports[0]);
}

#[test]
fn an_instruction_conditioned_head_matches_the_numpy_reference() {
    // golden-instruction/: the instruction's summary through `action_head.instruction_proj` into
    // the timestep embedding (the fixture's generator checks that it moves the actions).
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/golden-instruction");
    let (ckpt, reference) = load_from(dir);
    assert!(ckpt.config.action_head.instruction_conditioning);
    let reports = check_parity(&ckpt, &reference, DEFAULT_TOLERANCE).unwrap();
    assert_eq!(reports.len(), 1);
    assert_eq!(reports[0].component, "action_head");
    assert!(reports[0].passed, "{:?}", reports[0]);
}
