//! The training stages end to end on tiny generated datasets (`lerobot::synthetic_episode`) and a
//! reduced hamlet-tiny configuration: each stage lowers its loss, frozen tensors stay bit-exact,
//! `--resume` reproduces an uninterrupted run bit for bit, and the result serves through
//! `Policy::load`.
//!
//! `measure_steps_per_second` (ignored) times every stage on hamlet-tiny at batch 16:
//! `cargo test --test train_stages -- --ignored --nocapture measure` (HAMLET_MEASURE_STEPS steps
//! per stage, default 10).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::Tensor;
use hamlet::data::lerobot::{synthetic_episode, writer::write_dataset};
use hamlet::data::LeRobotDataset;
use hamlet::model::checkpoint::Checkpoint;
use hamlet::model::config::{ActionHeadConfig, LanguageConfig, PolicyConfig, VisionConfig};
use hamlet::model::policy::{Policy, Rgb8Image, StepInput};
use hamlet::model::MemoryMode;
use hamlet::train::stages::is_trainable;
use hamlet::train::{evaluate, train, CacheDtype, Stage, TrainArgs, TrainReport, TrainerState};

/// Two datasets, one task each, with instructions of different token counts (so batches run
/// in groups): 2 × 24 and 1 × 28 frames.
fn datasets(root: &Path) -> Vec<PathBuf> {
    let a = root.join("pick");
    let b = root.join("swap");
    let eps_a: Vec<_> = (0..2)
        .map(|i| synthetic_episode("pick the cube", 24, i as f32))
        .collect();
    write_dataset(&a, 10.0, &eps_a).expect("write dataset a");
    write_dataset(
        &b,
        10.0,
        &[synthetic_episode("swap the two cubes", 28, 5.0)],
    )
    .expect("write dataset b");
    vec![a, b]
}

/// hamlet-tiny's structure at a size that trains in seconds: 32² input (4 patches per view),
/// d = 64, one layer per part, horizon 4 (so history stride and TCL gap are 4), T = 3.
fn small_config() -> PolicyConfig {
    let mut cfg = PolicyConfig::tiny();
    cfg.vision = VisionConfig {
        image_size: 32,
        patch_size: 16,
        hidden_size: 32,
        num_layers: 1,
        num_heads: 2,
        intermediate_size: 64,
        layer_norm_eps: 1e-6,
        token_merge: 1,
        stem_patch: None,
    };
    cfg.language = LanguageConfig {
        vocab_size: 32,
        hidden_size: 64,
        num_layers: 1,
        num_heads: 4,
        num_kv_heads: 2,
        head_dim: 16,
        intermediate_size: 128,
        rms_norm_eps: 1e-6,
        rope_theta: 10_000.0,
    };
    cfg.hamlet.history_length = 3;
    cfg.hamlet.memory.num_layers = 1;
    cfg.hamlet.memory.ffn_dim = 128;
    cfg.action_head = ActionHeadConfig {
        action_horizon: 4,
        input_embedding_dim: 64,
        hidden_size: 64,
        future_tokens: 2,
        dit_layers: 2,
        dit_heads: 4,
        dit_head_dim: 16,
        dit_output_dim: 64,
        timestep_channels: 32,
        max_seq_len: 8,
        ..cfg.action_head
    };
    cfg.embodiment.instructions = vec!["pick the cube".into(), "swap the two cubes".into()];
    cfg
}

/// A random-init checkpoint of `small_config` with the data's statistics, standing in for a
/// trained base checkpoint as the --init of later stages.
fn init_checkpoint(dir: &Path, data: &[PathBuf]) -> PathBuf {
    let mut ckpt = Checkpoint::random_init(&small_config(), 11).expect("random init");
    let ds: Vec<LeRobotDataset> = data
        .iter()
        .map(|d| LeRobotDataset::open(d).expect("open"))
        .collect();
    ckpt.stats = hamlet::data::compute_stats(&ds).expect("stats");
    let out = dir.join("init");
    ckpt.save(&out).expect("save init");
    out
}

fn args(data: &[PathBuf], out: PathBuf, steps: u64, batch: usize, lr: f64) -> TrainArgs {
    let mut a = TrainArgs::new(data.to_vec(), out);
    a.steps = Some(steps);
    a.batch = Some(batch);
    a.lr = Some(lr);
    a.seed = Some(3);
    a.no_progress = true;
    a
}

fn bits(t: &Tensor) -> Vec<u32> {
    t.flatten_all()
        .and_then(|t| t.to_vec1::<f32>())
        .expect("f32 tensor")
        .into_iter()
        .map(f32::to_bits)
        .collect()
}

fn tensors(dir: &Path) -> HashMap<String, Tensor> {
    Checkpoint::load(dir).expect("load checkpoint").tensors
}

/// Every tensor the stage freezes is bit-exact, and the trainable ones moved.
fn assert_frozen(stage: Stage, before: &HashMap<String, Tensor>, after: &HashMap<String, Tensor>) {
    let (mut frozen, mut moved) = (0, 0);
    for (name, t) in before {
        let u = after.get(name).unwrap_or_else(|| panic!("{name} lost"));
        if is_trainable(stage, name) {
            moved += usize::from(bits(t) != bits(u));
        } else {
            assert_eq!(bits(t), bits(u), "{stage}: frozen tensor {name} changed");
            frozen += 1;
        }
    }
    assert!(
        frozen > 0 && moved > 0,
        "{stage}: {frozen} frozen, {moved} trained tensors moved"
    );
}

/// One step's input for `policy`: every camera a uniform image of `pixel`, a fixed state.
fn uniform_input(policy: &Policy, pixel: u8, tokens: Vec<u32>, noise_seed: u64) -> StepInput {
    let images = policy
        .config()
        .embodiment
        .cameras
        .iter()
        .map(|c| Rgb8Image {
            height: c.height,
            width: c.width,
            data: vec![pixel; (c.height * c.width * 3) as usize],
        })
        .collect();
    StepInput {
        images,
        state: vec![1.0, 0.0, 0.0, 0.0],
        tokens,
        noise_seed,
    }
}

/// Loads the checkpoint as served and steps one episode twice.
fn serve_two_steps(dir: &Path, mode: MemoryMode) {
    let policy = Policy::load(dir, None).expect("Policy::load of the trained checkpoint");
    assert_eq!(policy.memory_mode(), mode);
    let mut memory = vec![policy.new_memory()];
    let tokens = policy.tokenize("pick the cube").expect("tokenize");
    for step in 0..2u64 {
        let input = uniform_input(&policy, (step * 40) as u8, tokens.clone(), step);
        let out = policy.step(&[input], &mut memory).expect("step");
        let k = policy.config().action_head.action_horizon;
        assert_eq!(out[0].actions.len(), k * 4);
        assert!(out[0].actions.iter().all(|a| a.is_finite()));
    }
}

#[test]
fn base_lowers_the_flow_matching_loss_and_serves_single_frame() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let config = tmp.path().join("config.json");
    std::fs::write(
        &config,
        serde_json::to_string(&small_config()).expect("json"),
    )
    .expect("write config");
    let out = tmp.path().join("base");
    let mut a = args(&data, out.clone(), 60, 8, 3e-3);
    a.config = config.display().to_string();
    a.checkpoint_every = 0;
    let report = train(Stage::Base, &a).expect("train base");
    assert_eq!(
        (report.steps, report.memory_mode),
        (60, MemoryMode::SingleFrame)
    );
    eprintln!("{}", report.summary());

    // The same fixed batches, noise and times before and after.
    let init = tmp.path().join("init");
    let mut start = Checkpoint::random_init(&small_config(), 3).expect("init");
    start.stats = Checkpoint::load(&out).expect("load").stats;
    start.save(&init).expect("save");
    let before = evaluate(Stage::Base, &init, &data, 4, 8, 99)
        .expect("eval init")
        .loss;
    let after = evaluate(Stage::Base, &out, &data, 4, 8, 99)
        .expect("eval trained")
        .loss;
    eprintln!("base: eval loss {before:.4} → {after:.4}");
    assert!(after < 0.9 * before, "base loss {before} → {after}");
    let state = TrainerState::load(&out).expect("state");
    assert_eq!(state.log.len(), 60);
    assert_eq!(state.run.stage, Stage::Base);
    serve_two_steps(&out, MemoryMode::SingleFrame);
}

#[test]
fn scene_pretraining_makes_the_scene_readable_trains_the_backbone_only_and_serves() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let run = |steps: u64| {
        let out = tmp.path().join(format!("scene-{steps}"));
        let mut a = args(&data, out.clone(), steps, 8, 3e-3);
        a.init = Some(init.clone());
        a.checkpoint_every = 0;
        let report = train(Stage::Scene, &a).expect("train scene");
        assert_eq!(report.memory_mode, MemoryMode::SingleFrame);
        out
    };
    let (one, trained) = (run(1), run(80));
    // Both probes exist (made for [environment_state ‖ state] = 2 + 4 values) and are trained;
    // the action head and the memory module are untouched.
    let t = tensors(&trained);
    assert_eq!(t["scene_probe.moments.bias"].dims(), [6]);
    assert_eq!(t["scene_probe.images.weight"].dims(), [6, 64]);
    assert_frozen(Stage::Scene, &tensors(&init), &t);
    // The same fixed batches for both checkpoints: the regression error falls.
    let before = evaluate(Stage::Scene, &one, &data, 4, 8, 99).expect("eval one step");
    let after = evaluate(Stage::Scene, &trained, &data, 4, 8, 99).expect("eval trained");
    eprintln!(
        "scene: eval loss {:.4} → {:.4}, metrics {:?} → {:?}",
        before.loss, after.loss, before.metrics, after.metrics
    );
    assert!(
        after.loss < 0.5 * before.loss,
        "scene loss {} → {}",
        before.loss,
        after.loss
    );
    for key in ["moments_rmse", "images_rmse"] {
        assert!(after.metrics[key] < before.metrics[key], "{key}");
    }
    // The probes are extra tensors: the checkpoint serves as a plain single-frame policy.
    serve_two_steps(&trained, MemoryMode::SingleFrame);

    // The stage computes its normalization from --data unless --keep-stats keeps the init's
    // (a trained policy's head was trained on its own). An init whose stats differ tells them apart.
    let read_stats = |dir: &Path| -> serde_json::Value {
        let text = std::fs::read_to_string(dir.join("stats.json")).expect("stats.json");
        serde_json::from_str(&text).expect("stats json")
    };
    let shifted = tmp.path().join("init-shifted-stats");
    Checkpoint::load(&init)
        .expect("load init")
        .save(&shifted)
        .expect("copy init");
    let mut stats = read_stats(&shifted);
    stats["action"]["mean"][0] = serde_json::json!(0.75);
    std::fs::write(shifted.join("stats.json"), stats.to_string()).expect("write stats");
    for keep in [true, false] {
        let mut a = args(
            &data,
            tmp.path().join(format!("scene-keep-{keep}")),
            1,
            8,
            1e-3,
        );
        a.init = Some(shifted.clone());
        a.keep_stats = keep;
        train(Stage::Scene, &a).expect("train scene");
        let mean0 = read_stats(&a.out)["action"]["mean"][0]
            .as_f64()
            .expect("a number");
        assert_eq!(
            mean0 == 0.75,
            keep,
            "--keep-stats {keep}: action mean[0] {mean0}"
        );
    }
    let mut a = args(&data, tmp.path().join("scene-keep-no-init"), 1, 8, 1e-3);
    a.keep_stats = true;
    let err = train(Stage::Scene, &a)
        .expect_err("nothing to keep")
        .to_string();
    assert!(
        err.contains("--keep-stats") && err.contains("--init"),
        "{err}"
    );

    // Data without the simulator's scene vector is named.
    let plain = tmp.path().join("plain");
    let mut e = synthetic_episode("pick the cube", 24, 0.0);
    e.env_states.clear();
    write_dataset(&plain, 10.0, &[e]).expect("write");
    let mut a = args(
        std::slice::from_ref(&plain),
        tmp.path().join("scene-plain"),
        2,
        8,
        1e-3,
    );
    a.init = Some(init.clone());
    let err = train(Stage::Scene, &a)
        .expect_err("no scene vector")
        .to_string();
    assert!(
        err.contains("plain") && err.contains("observation.environment_state"),
        "{err}"
    );
}

/// Names the synthetic datasets' scene vector and state in `meta/info.json`, as
/// `hamlet_sim.record` does (the writer leaves them null).
fn name_scene_features(dir: &Path, env: &[&str], state: &[&str]) {
    let path = dir.join("meta/info.json");
    let mut info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("info.json")).expect("json");
    info["features"]["observation.environment_state"]["names"] = serde_json::json!(env);
    info["features"]["observation.state"]["names"] = serde_json::json!(state);
    std::fs::write(&path, info.to_string()).expect("write info.json");
}

#[test]
fn scene_gripper_offsets_widen_the_probe_train_and_are_checked() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let scene_args = |name: &str, steps: u64, radius: f64| {
        let mut a = args(&data, tmp.path().join(name), steps, 8, 3e-3);
        a.init = Some(init.clone());
        a.checkpoint_every = 0;
        a.gripper_offsets = Some(radius);
        a
    };
    // Without names there is no pair to take an offset of: the error says what is missing.
    let err = train(Stage::Scene, &scene_args("unnamed", 1, 0.5))
        .expect_err("no names")
        .to_string();
    assert!(
        err.contains("--gripper-offsets") && err.contains("P.x"),
        "{err}"
    );
    for d in &data {
        name_scene_features(d, &["cube.x", "cube.y"], &["x", "y", "z", "gripper"]);
    }
    // One object: [environment_state ‖ state ‖ offset] = 2 + 4 + 2 values.
    let (one, trained) = (
        scene_args("offsets-1", 1, 0.5),
        scene_args("offsets-80", 80, 0.5),
    );
    train(Stage::Scene, &one).expect("train scene 1 step");
    train(Stage::Scene, &trained).expect("train scene");
    let t = tensors(&trained.out);
    assert_eq!(t["scene_probe.moments.bias"].dims(), [8]);
    assert_eq!(
        TrainerState::load(&trained.out)
            .expect("state")
            .run
            .gripper_offsets,
        0.5
    );
    // evaluate() takes the radius from the run: the same 8 targets, and the error falls.
    let before = evaluate(Stage::Scene, &one.out, &data, 4, 8, 99).expect("eval one step");
    let after = evaluate(Stage::Scene, &trained.out, &data, 4, 8, 99).expect("eval trained");
    assert!(
        after.loss < 0.5 * before.loss,
        "scene loss {} → {}",
        before.loss,
        after.loss
    );
    // Resuming with another radius would train another target.
    let mut resumed = scene_args("offsets-80", 80, 0.25);
    resumed.resume = true;
    let err = train(Stage::Scene, &resumed)
        .expect_err("radius changed")
        .to_string();
    assert!(err.contains("gripper-offsets"), "{err}");
    // Only the scene stage has the target, and a radius is ≥ 0.
    let mut a = scene_args("offsets-hamlet", 1, 0.5);
    let err = train(Stage::Hamlet, &a)
        .expect_err("not a scene run")
        .to_string();
    assert!(
        err.contains("--gripper-offsets") && err.contains("scene"),
        "{err}"
    );
    a.gripper_offsets = Some(-1.0);
    let err = train(Stage::Scene, &a).expect_err("negative").to_string();
    assert!(err.contains("--gripper-offsets -1"), "{err}");
}

#[test]
fn hamlet_trains_memory_and_head_only_and_serves_with_memory() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let out = tmp.path().join("hamlet");
    let mut a = args(&data, out.clone(), 60, 8, 3e-3);
    a.init = Some(init.clone());
    let report = train(Stage::Hamlet, &a).expect("train hamlet");
    eprintln!("{}", report.summary());
    // Every frame through the frozen backbone exactly once: 24 + 24 + 28.
    assert_eq!(report.cached_frames, 76);
    assert_eq!(report.memory_mode, MemoryMode::Hamlet);
    assert_frozen(Stage::Hamlet, &tensors(&init), &tensors(&out));
    let before = evaluate(Stage::Hamlet, &init, &data, 4, 8, 99)
        .expect("eval init")
        .loss;
    let after = evaluate(Stage::Hamlet, &out, &data, 4, 8, 99)
        .expect("eval trained")
        .loss;
    eprintln!("hamlet: eval loss {before:.4} → {after:.4}");
    assert!(after < 0.8 * before, "hamlet loss {before} → {after}");
    serve_two_steps(&out, MemoryMode::Hamlet);
}

#[test]
fn tcl_separates_positives_from_negatives_with_the_backbone_frozen() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let out = tmp.path().join("tcl");
    let mut a = args(&data, out.clone(), 30, 8, 3e-3);
    a.init = Some(init.clone());
    let report = train(Stage::Tcl, &a).expect("train tcl");
    eprintln!("{}", report.summary());
    assert_frozen(Stage::Tcl, &tensors(&init), &tensors(&out));
    let before = evaluate(Stage::Tcl, &init, &data, 4, 8, 99).expect("eval init");
    let after = evaluate(Stage::Tcl, &out, &data, 4, 8, 99).expect("eval trained");
    eprintln!("tcl: before {before:?}\ntcl: after {after:?}");
    assert!(
        after.loss < before.loss,
        "tcl loss {} → {}",
        before.loss,
        after.loss
    );
    let (pos, neg) = (after.metrics["pos_sim"], after.metrics["neg_sim"]);
    assert!(
        pos > neg,
        "positive similarity {pos} must exceed negative {neg}"
    );
    let margin = |m: &std::collections::BTreeMap<String, f64>| m["pos_sim"] - m["neg_sim"];
    assert!(margin(&after.metrics) > margin(&before.metrics));
    // A TCL checkpoint serves single-frame (its memory module is untrained).
    serve_two_steps(&out, MemoryMode::SingleFrame);
}

#[test]
fn kept_checkpoints_are_the_run_at_each_save() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let out = tmp.path().join("kept");
    let mut a = args(&data, out.clone(), 4, 4, 1e-3);
    a.init = Some(init);
    a.checkpoint_every = 2;
    a.keep_checkpoints = true;
    train(Stage::Hamlet, &a).expect("train");
    let (two, four) = (
        hamlet::train::kept_checkpoint_dir(&out, 2),
        hamlet::train::kept_checkpoint_dir(&out, 4),
    );
    assert_eq!(two, out.join("step-000002"));
    let mut kept: Vec<String> = std::fs::read_dir(&out)
        .expect("read out")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    kept.sort();
    assert_eq!(kept, ["step-000002", "step-000004"]);
    assert_eq!(TrainerState::load(&two).expect("state").step, 2);
    assert!(
        !two.join("optimizer.safetensors").exists(),
        "a kept checkpoint is for serving"
    );
    // The last kept copy is the run's final checkpoint; the step-2 copy is an earlier point.
    let (last, final_, early) = (tensors(&four), tensors(&out), tensors(&two));
    let mut differs = false;
    for (name, t) in &final_ {
        assert_eq!(
            bits(t),
            bits(&last[name]),
            "{name}: step-4 copy is not the final checkpoint"
        );
        differs |= bits(t) != bits(&early[name]);
    }
    assert!(differs, "the step-2 copy equals the final checkpoint");
    serve_two_steps(&two, MemoryMode::Hamlet);
}

#[test]
fn resume_continues_bit_for_bit() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    // hamlet (frame cache, whose resumed copy starts empty), tcl (cache + augmentations) and
    // base (everything trainable).
    for stage in [Stage::Hamlet, Stage::Tcl, Stage::Base] {
        let straight = tmp.path().join(format!("{stage}-straight"));
        let split = tmp.path().join(format!("{stage}-split"));
        let mut a = args(&data, straight.clone(), 8, 6, 1e-3);
        a.init = Some(init.clone());
        train(stage, &a).expect("uninterrupted run");

        let mut first = a.clone();
        first.out = split.clone();
        first.stop_at = Some(4);
        let r = train(stage, &first).expect("first half");
        assert_eq!(r.steps, 4);
        assert_eq!(TrainerState::load(&split).expect("state").step, 4);

        let mut second = a.clone();
        second.out = split.clone();
        second.resume = true;
        second.init = None;
        let r = train(stage, &second).expect("resumed half");
        assert_eq!((r.steps, r.steps_this_run), (8, 4));

        let (x, y) = (tensors(&straight), tensors(&split));
        assert_eq!(x.len(), y.len());
        for (name, t) in &x {
            assert_eq!(
                bits(t),
                bits(&y[name]),
                "{stage}: {name} differs after resume"
            );
        }
        let (sx, sy) = (
            TrainerState::load(&straight).expect("state"),
            TrainerState::load(&split).expect("state"),
        );
        assert_eq!(sx.log, sy.log, "{stage}: loss histories differ");
        let ox = candle_core::safetensors::load(
            straight.join("optimizer.safetensors"),
            &candle_core::Device::Cpu,
        )
        .expect("opt");
        let oy = candle_core::safetensors::load(
            split.join("optimizer.safetensors"),
            &candle_core::Device::Cpu,
        )
        .expect("opt");
        for (name, t) in &ox {
            if t.dtype() == candle_core::DType::F32 {
                assert_eq!(
                    bits(t),
                    bits(&oy[name]),
                    "{stage}: optimizer {name} differs"
                );
            }
        }
    }
}

#[test]
fn multiframe_trains_and_serves_multi_frame() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let out = tmp.path().join("multi");
    let mut a = args(&data, out.clone(), 3, 4, 1e-3);
    a.init = Some(init.clone());
    a.history = Some(2);
    let report = train(Stage::Multiframe, &a).expect("train multiframe");
    assert_eq!(report.memory_mode, MemoryMode::MultiFrame);
    let ckpt = Checkpoint::load(&out).expect("load");
    assert_eq!(ckpt.config.hamlet.history_length, 2);
    assert_frozen(Stage::Multiframe, &tensors(&init), &ckpt.tensors);
    serve_two_steps(&out, MemoryMode::MultiFrame);
}

#[test]
fn mistakes_are_named() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let out = tmp.path().join("run");
    let err = train(Stage::Tcl, &args(&data, out.clone(), 2, 4, 1e-3))
        .unwrap_err()
        .to_string();
    assert!(err.contains("--init"), "{err}");

    let mut a = args(&data, out.clone(), 2, 4, 1e-3);
    a.init = Some(init);
    a.stop_at = Some(1);
    train(Stage::Hamlet, &a).expect("one step");
    let err = train(Stage::Hamlet, &a).unwrap_err().to_string();
    assert!(
        err.contains("--resume") && err.contains("trainer_state.json"),
        "{err}"
    );
    let mut b = a.clone();
    b.resume = true;
    b.lr = Some(5e-4);
    let err = train(Stage::Hamlet, &b).unwrap_err().to_string();
    assert!(
        err.contains("--lr 0.0005") && err.contains("saved: 0.001"),
        "{err}"
    );
    let mut c = a.clone();
    c.resume = true;
    let err = train(Stage::Base, &c).unwrap_err().to_string();
    assert!(err.contains("stage base (saved: hamlet)"), "{err}");

    // An instruction outside a checkpoint's closed vocabulary names the tokenizer file.
    let odd = tmp.path().join("odd");
    write_dataset(
        &odd,
        10.0,
        &[synthetic_episode("juggle the spheres", 20, 0.0)],
    )
    .expect("write");
    let mut d = args(&[odd], tmp.path().join("odd-run"), 2, 4, 1e-3);
    d.init = a.init.clone();
    let err = train(Stage::Hamlet, &d).unwrap_err().to_string();
    assert!(
        err.contains("tokenizer.json") && err.contains("juggle"),
        "{err}"
    );

    // An init that lacks a tensor the stage builds names the init and the tensor, once.
    let mut partial = Checkpoint::load(a.init.as_ref().expect("init")).expect("load init");
    partial
        .tensors
        .retain(|name, _| !name.starts_with("action_head."));
    let partial_dir = tmp.path().join("backbone-only");
    partial.save(&partial_dir).expect("save");
    let mut f = args(&data, tmp.path().join("partial-run"), 2, 4, 1e-3);
    f.init = Some(partial_dir);
    let err = format!(
        "{:#}",
        anyhow::Error::from(train(Stage::Base, &f).unwrap_err())
    );
    assert!(
        err.contains("backbone-only") && err.contains("base stage"),
        "{err}"
    );
    assert_eq!(
        err.matches("missing tensor `action_head.").count(),
        1,
        "{err}"
    );

    // As the binary prints it (`{:#}`, the whole chain): the file once, the OS error once.
    let mut e = args(&data, tmp.path().join("no-config-run"), 2, 4, 1e-3);
    let missing = tmp.path().join("no-such-config.json");
    e.config = missing.display().to_string();
    let err = format!(
        "{:#}",
        anyhow::Error::from(train(Stage::Base, &e).unwrap_err())
    );
    assert!(err.contains("no-such-config.json"), "{err}");
    let os_error = std::fs::read(&missing).unwrap_err().to_string();
    assert_eq!(err.matches(&os_error).count(), 1, "{err}");
}

/// Steps per second of every stage on hamlet-tiny at batch 16 (printed, not asserted).
#[test]
#[ignore = "timing run: cargo test --test train_stages -- --ignored --nocapture measure"]
fn measure_steps_per_second() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let root = tmp.path();
    // 4 episodes of 100 frames: 400 frames, in the range of one simulator task's demonstrations.
    let dir = root.join("pick");
    let eps: Vec<_> = (0..4)
        .map(|i| synthetic_episode(hamlet::model::config::SIM_INSTRUCTIONS[0], 100, i as f32))
        .collect();
    write_dataset(&dir, 10.0, &eps).expect("write");
    let data = vec![dir];
    let steps: u64 = std::env::var("HAMLET_MEASURE_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let base = root.join("base");
    let mut a = args(&data, base.clone(), steps, 16, 1e-4);
    a.checkpoint_every = 0;
    let r = train(Stage::Base, &a).expect("base");
    println!("hamlet-tiny batch 16 | {}", r.summary());
    for stage in [Stage::Tcl, Stage::Hamlet, Stage::Multiframe] {
        let mut a = args(&data, root.join(stage.as_str()), steps, 16, 1e-4);
        a.init = Some(base.clone());
        a.checkpoint_every = 0;
        let r = train(stage, &a).expect("stage");
        println!("hamlet-tiny batch 16 | {}", r.summary());
    }
}

/// `hamlet model replay`: one call per chunk of every episode, each frame's recorded action
/// compared once, and a mean-action baseline computed here independently from the parquet
/// actions and the checkpoint's min-max statistics.
#[test]
fn replay_compares_every_recorded_action_once_beside_the_mean_action_baseline() {
    use hamlet::train::replay::{load_and_replay, EpisodeRange};
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let report = load_and_replay(
        Some(&init),
        None,
        &data,
        EpisodeRange {
            first: 0,
            count: 10,
        },
    )
    .expect("replay");
    assert_eq!(report.memory_mode, "hamlet");
    let stats = Checkpoint::load(&init).expect("load").stats;
    let k = small_config().action_head.action_horizon;
    for (d, path) in report.datasets.iter().zip(&data) {
        let ds = LeRobotDataset::open(path).expect("open");
        let lens: Vec<usize> = ds.episodes().iter().map(|e| e.len()).collect();
        assert_eq!(d.episodes, lens.len());
        assert_eq!(d.calls, lens.iter().map(|n| n.div_ceil(k)).sum::<usize>());
        // Normalize by hand: 2·(x − min)/(max − min) − 1 per dimension.
        let (lo, hi) = (&stats.action.min, &stats.action.max);
        let rows: Vec<Vec<f64>> = ds
            .episodes()
            .iter()
            .flat_map(|e| {
                e.actions()
                    .chunks(4)
                    .map(|r| r.to_vec())
                    .collect::<Vec<_>>()
            })
            .map(|r| {
                r.iter()
                    .enumerate()
                    .map(|(i, &x)| {
                        let span = (hi[i] - lo[i]) as f64;
                        if span == 0.0 {
                            0.0
                        } else {
                            2.0 * (x - lo[i]) as f64 / span - 1.0
                        }
                    })
                    .collect()
            })
            .collect();
        let n = rows.len() as f64;
        let mean: Vec<f64> = (0..4)
            .map(|i| rows.iter().map(|r| r[i]).sum::<f64>() / n)
            .collect();
        let baseline = rows
            .iter()
            .flat_map(|r| r.iter().zip(&mean).map(|(x, m)| (x - m).abs()))
            .sum::<f64>()
            / (4.0 * n);
        assert!(
            (d.error.mean_action_baseline - baseline).abs() < 1e-5,
            "{}: baseline {} vs {baseline} computed here",
            path.display(),
            d.error.mean_action_baseline
        );
        assert_eq!(d.error.per_dim.len(), 4);
        assert!(d.error.mean_abs.is_finite() && d.error.mean_abs > 0.0);
    }
}

/// `--freeze backbone.`: the base stage trains the action head only; every backbone tensor is
/// bit-exact afterwards, the head's moved, and the run records the prefixes for `--resume`.
#[test]
fn freeze_keeps_the_named_tensors_bit_exact() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let out = tmp.path().join("frozen");
    let mut a = args(&data, out.clone(), 5, 4, 3e-3);
    a.init = Some(init.clone());
    a.freeze = vec!["backbone.".into()];
    a.checkpoint_every = 0;
    train(Stage::Base, &a).expect("train base with a frozen backbone");
    let (before, after) = (tensors(&init), tensors(&out));
    let (mut frozen, mut moved) = (0, 0);
    for (name, t) in &before {
        let same = bits(t) == bits(&after[name]);
        if name.starts_with("backbone.") {
            assert!(same, "{name} changed although frozen");
            frozen += 1;
        } else if name.starts_with("action_head.") && !name.contains("moment_to_repr") {
            moved += usize::from(!same);
        }
    }
    assert!(
        frozen > 10 && moved > 10,
        "{frozen} frozen, {moved} head tensors moved"
    );
    let state = TrainerState::load(&out).expect("state");
    assert_eq!(state.run.freeze, vec!["backbone.".to_string()]);
}

/// A `--freeze` prefix that matches no tensor is refused with a message naming it.
#[test]
fn a_freeze_prefix_that_matches_nothing_is_an_error() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let mut a = args(&data, tmp.path().join("typo"), 2, 2, 1e-3);
    a.init = Some(init);
    a.freeze = vec!["bakbone.".into()];
    let err = train(Stage::Base, &a)
        .expect_err("a typo must not train")
        .to_string();
    assert!(
        err.contains("\"bakbone.\"") && err.contains("matches no tensor"),
        "{err}"
    );
}

/// With every `backbone.` tensor frozen the base stage reads the backbone's outputs from a
/// per-frame cache instead of running it each step; the loss must be the one the trainable
/// path computes. Compared on step 0 (before any update) of the same seed: the trainable
/// backbone's run, the frozen one's, and `evaluate` (everything frozen, so cached as well).
#[test]
fn the_cached_frozen_backbone_base_computes_the_same_loss() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let first_loss = |name: &str, freeze: Vec<String>| -> (f64, usize) {
        let out = tmp.path().join(name);
        let mut a = args(&data, out.clone(), 1, 6, 1e-3);
        a.init = Some(init.clone());
        a.freeze = freeze;
        a.checkpoint_every = 0;
        let report = train(Stage::Base, &a).expect("train base");
        let state = TrainerState::load(&out).expect("state");
        (state.log[0].loss, report.cached_frames)
    };
    let (trainable, trainable_cached) = first_loss("trainable", Vec::new());
    let (frozen, frozen_cached) = first_loss("frozen", vec!["backbone.".into()]);
    assert_eq!(trainable_cached, 0, "a trainable backbone cannot be cached");
    assert!(
        frozen_cached >= 6,
        "the frozen run cached {frozen_cached} frames"
    );
    let evaluated = evaluate(Stage::Base, &init, &data, 1, 6, 3)
        .expect("evaluate")
        .loss;
    for (what, loss) in [("frozen", frozen), ("evaluate", evaluated)] {
        assert!(
            (loss - trainable).abs() < 1e-5 * trainable.abs().max(1.0),
            "{what}: step-0 loss {loss} vs the trainable path's {trainable}"
        );
    }
}

/// `--state-dropout P` hides the state of some samples (the loss of step 0 changes), leaves a
/// run without it untouched (P = 0 is bit-identical to no flag), is stored in the run config,
/// must match on resume, and must be a probability.
#[test]
fn state_dropout_changes_what_the_model_sees_and_is_part_of_the_run() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let run = |name: &str, dropout: Option<f64>| -> Result<(f64, PathBuf), String> {
        let out = tmp.path().join(name);
        let mut a = args(&data, out.clone(), 2, 6, 1e-3);
        a.init = Some(init.clone());
        a.state_dropout = dropout;
        a.checkpoint_every = 0;
        train(Stage::Base, &a).map_err(|e| e.to_string())?;
        let state = TrainerState::load(&out).expect("state");
        Ok((state.log[0].loss, out))
    };
    let (plain, _) = run("plain", None).expect("no dropout");
    let (zero, _) = run("zero", Some(0.0)).expect("dropout 0");
    let (half, half_dir) = run("half", Some(0.5)).expect("dropout 0.5");
    assert_eq!(
        plain.to_bits(),
        zero.to_bits(),
        "P = 0 must not touch the run"
    );
    assert!(
        (half - plain).abs() > 1e-6,
        "dropout 0.5 left the loss at {half}"
    );
    assert_eq!(
        TrainerState::load(&half_dir)
            .expect("state")
            .run
            .state_dropout,
        0.5
    );

    let mut resume = args(&data, half_dir, 2, 6, 1e-3);
    resume.init = Some(init.clone());
    resume.resume = true;
    resume.state_dropout = Some(0.2);
    let err = train(Stage::Base, &resume)
        .expect_err("a different dropout on resume")
        .to_string();
    assert!(err.contains("--state-dropout 0.2"), "{err}");

    let err = run("bad", Some(1.0)).expect_err("dropout 1 is refused");
    assert!(
        err.contains("--state-dropout 1 is not a probability"),
        "{err}"
    );
}

/// `--state-mask-token`: the init checkpoint lacks the token, so the run makes it; the token is
/// trained (it moves), saved, and the checkpoint serves; the hidden samples are the same draws
/// as with the zeroed state, yet the loss differs (the hidden states now look different);
/// the flag is part of the run on resume and is refused without --state-dropout.
#[test]
fn the_state_mask_token_is_made_trained_saved_and_part_of_the_run() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let token = "action_head.state_mask_token";
    assert!(!tensors(&init).contains_key(token));
    let run = |name: &str,
               steps: u64,
               dropout: Option<f64>,
               mask: bool|
     -> Result<(f64, PathBuf), String> {
        let out = tmp.path().join(name);
        let mut a = args(&data, out.clone(), steps, 6, 1e-2);
        a.init = Some(init.clone());
        a.state_dropout = dropout;
        a.state_mask_token = mask;
        a.checkpoint_every = 0;
        train(Stage::Base, &a).map_err(|e| e.to_string())?;
        let state = TrainerState::load(&out).expect("state");
        Ok((state.log[0].loss, out))
    };
    let (zeroed, zeroed_dir) = run("zeroed", 2, Some(0.9), false).expect("zeroed state");
    assert!(
        !tensors(&zeroed_dir).contains_key(token),
        "no token without the flag"
    );
    let (masked, masked_dir) = run("masked", 2, Some(0.9), true).expect("mask token");
    assert!(
        (masked - zeroed).abs() > 1e-6,
        "the mask token left the first loss at {masked}, as with the state zeroed"
    );
    // Both runs make the same token (same seed); if it trains, 6 steps leave it elsewhere than 2.
    let (_, longer_dir) = run("masked-longer", 6, Some(0.9), true).expect("mask token, 6 steps");
    let (a, b) = (&tensors(&masked_dir)[token], &tensors(&longer_dir)[token]);
    assert_eq!(a.dims(), &[64]);
    assert_ne!(bits(a), bits(b), "the mask token did not train");
    assert!(
        TrainerState::load(&masked_dir)
            .expect("state")
            .run
            .state_mask_token,
        "the run config does not record the mask token"
    );
    serve_two_steps(&masked_dir, MemoryMode::SingleFrame);

    let mut resume = args(&data, zeroed_dir, 2, 6, 1e-2);
    resume.init = Some(init.clone());
    resume.resume = true;
    resume.state_mask_token = true;
    let err = train(Stage::Base, &resume)
        .expect_err("the mask token on resuming a zeroed-state run")
        .to_string();
    assert!(err.contains("--state-mask-token"), "{err}");

    let err = run("no-dropout", 2, None, true).expect_err("the mask token without dropout");
    assert!(
        err.contains("--state-mask-token") && err.contains("--state-dropout"),
        "{err}"
    );
}

/// One step of a fresh episode of `policy` with `instruction`, on fixed images and state.
fn first_actions(policy: &Policy, instruction: &str) -> Vec<f32> {
    let tokens = policy.tokenize(instruction).expect("tokenize");
    let input = uniform_input(policy, 90, tokens, 7);
    let mut memory = vec![policy.new_memory()];
    policy.step(&[input], &mut memory).expect("step")[0]
        .actions
        .clone()
}

#[test]
fn instruction_conditioning_is_made_trained_saved_and_served() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let weight = "action_head.instruction_proj.weight";
    assert!(!tensors(&init).contains_key(weight));
    let out = tmp.path().join("told");
    let mut a = args(&data, out.clone(), 20, 8, 3e-3);
    a.init = Some(init.clone());
    a.instruction_conditioning = true;
    a.checkpoint_every = 0;
    train(Stage::Hamlet, &a).expect("train hamlet with the instruction");
    let trained = tensors(&out);
    // Made at zero, trained off it (both instructions are in the data).
    let w = trained[weight]
        .abs()
        .and_then(|t| t.max_all())
        .and_then(|t| t.to_scalar::<f32>())
        .expect("the projection");
    assert!(w > 0.0, "the instruction projection did not train");
    assert!(trained.contains_key("action_head.instruction_proj.bias"));
    let state = TrainerState::load(&out).expect("state");
    assert!(
        state.run.instruction_conditioning,
        "the run does not record it"
    );
    let policy = Policy::load(&out, None).expect("load the trained checkpoint");
    assert!(policy.config().action_head.instruction_conditioning);
    assert!(policy.action_head().reads_instruction());
    let (pick, swap) = (
        first_actions(&policy, "pick the cube"),
        first_actions(&policy, "swap the two cubes"),
    );
    let apart = pick
        .iter()
        .zip(&swap)
        .map(|(p, s)| (p - s).abs())
        .fold(0.0f32, f32::max);
    assert!(
        apart > 0.0,
        "the served policy answers both instructions alike"
    );

    // A run without it has none, and cannot take it up on resuming.
    let plain = tmp.path().join("plain");
    let mut p = args(&data, plain.clone(), 2, 8, 3e-3);
    p.init = Some(init.clone());
    train(Stage::Hamlet, &p).expect("train hamlet");
    assert!(!tensors(&plain).contains_key(weight));
    p.resume = true;
    p.steps = Some(4);
    p.instruction_conditioning = true;
    let err = train(Stage::Hamlet, &p)
        .expect_err("conditioning switched on when resuming")
        .to_string();
    assert!(err.contains("instruction-conditioning"), "{err}");
    let mut t = args(&data, tmp.path().join("tcl"), 2, 8, 3e-3);
    t.init = Some(init);
    t.instruction_conditioning = true;
    let err = train(Stage::Tcl, &t)
        .expect_err("tcl has no action head")
        .to_string();
    assert!(err.contains("--instruction-conditioning"), "{err}");
}

/// `--hold-dims` is stored in the run config, must match on resume, is refused by a stage without
/// action targets (tcl), and a dimension the model's actions do not have is refused with the
/// flag, the dimension and the width named.
/// (What it does to a sample's padded rows is the sampler's unit test.)
#[test]
fn hold_dims_are_part_of_the_run_and_checked_against_the_action_width() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let run = |name: &str, dims: Vec<usize>| -> Result<PathBuf, String> {
        let out = tmp.path().join(name);
        let mut a = args(&data, out.clone(), 2, 6, 1e-3);
        a.init = Some(init.clone());
        a.hold_dims = dims;
        a.checkpoint_every = 0;
        train(Stage::Base, &a).map_err(|e| e.to_string())?;
        Ok(out)
    };
    let held = run("held", vec![0, 1, 2]).expect("hold x, y, z");
    assert_eq!(
        TrainerState::load(&held).expect("state").run.hold_dims,
        vec![0, 1, 2]
    );

    let mut resume = args(&data, held, 2, 6, 1e-3);
    resume.init = Some(init.clone());
    resume.resume = true;
    resume.hold_dims = vec![0];
    let err = train(Stage::Base, &resume)
        .expect_err("other hold dims on resume")
        .to_string();
    assert!(err.contains("hold-dims"), "{err}");

    let width = Checkpoint::load(&init)
        .expect("init")
        .config
        .embodiment
        .action_dim;
    let err = run("bad", vec![width]).expect_err("a dimension past the width");
    assert!(
        err.contains(&format!("--hold-dims {width}"))
            && err.contains(&format!("{width} dimensions")),
        "{err}"
    );

    let mut tcl = args(&data, tmp.path().join("tcl"), 2, 6, 1e-3);
    tcl.init = Some(init.clone());
    tcl.hold_dims = vec![0];
    let err = train(Stage::Tcl, &tcl)
        .expect_err("tcl has no action targets")
        .to_string();
    assert!(err.contains("--hold-dims") && err.contains("tcl"), "{err}");
}

/// `--lead-weight N:W` reweighs the flow-matching loss by chunk position: W = 1 is the plain run
/// bit for bit, another W changes step 0's loss, the choice is stored in the run config and must
/// match on resume, and a lead longer than the chunk or a stage without an action head is refused.
#[test]
fn lead_weight_reweighs_the_loss_and_is_part_of_the_run() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let horizon = Checkpoint::load(&init)
        .expect("init")
        .config
        .action_head
        .action_horizon;
    let run = |name: &str, stage: Stage, lead: Option<&str>| -> Result<(f64, PathBuf), String> {
        let out = tmp.path().join(name);
        let mut a = args(&data, out.clone(), 2, 6, 1e-3);
        a.init = Some(init.clone());
        a.lead_weight = lead.map(|s| s.parse().expect("parse"));
        a.checkpoint_every = 0;
        train(stage, &a).map_err(|e| e.to_string())?;
        let state = TrainerState::load(&out).expect("state");
        Ok((state.log[0].loss, out))
    };
    let (plain, _) = run("plain", Stage::Base, None).expect("no weighting");
    let (one, _) = run("one", Stage::Base, Some("1:1")).expect("weight 1");
    let (lead, lead_dir) = run("lead", Stage::Base, Some("1:8")).expect("weight 8");
    // W = 1 gives weights of exactly 1; only the product by them differs from the plain path.
    assert!(
        (one - plain).abs() <= 1e-6 * plain,
        "W = 1 moved the loss: {one} against {plain}"
    );
    assert!(
        (lead - plain).abs() > 1e-4 * plain,
        "1:8 left the loss at {lead} (plain {plain})"
    );
    let saved = TrainerState::load(&lead_dir)
        .expect("state")
        .run
        .lead_weight;
    assert_eq!(saved.map(|lw| lw.to_string()).as_deref(), Some("1:8"));

    let mut resume = args(&data, lead_dir, 2, 6, 1e-3);
    resume.init = Some(init.clone());
    resume.resume = true;
    resume.lead_weight = Some("1:2".parse().expect("parse"));
    let err = train(Stage::Base, &resume)
        .expect_err("another lead weight on resume")
        .to_string();
    assert!(err.contains("--lead-weight 1:2"), "{err}");

    let too_long = format!("{}:2", horizon + 1);
    let err = run("long", Stage::Base, Some(&too_long)).expect_err("lead longer than the chunk");
    assert!(
        err.contains(&format!("action horizon ({horizon})")),
        "{err}"
    );
    let err = run("tcl", Stage::Tcl, Some("1:2")).expect_err("tcl has no action head");
    assert!(
        err.contains("--lead-weight") && err.contains("tcl"),
        "{err}"
    );
}

/// `--cache-dtype f16|bf16` rounds the cached backbone outputs once and nothing else: the
/// hamlet stage's step-0 loss moves by rounding error only (but does move, so the rounding
/// happened), the choice is stored in the run config, and resuming with another one is refused.
#[test]
fn a_half_precision_cache_rounds_the_cached_features_only() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let run = |name: &str, dtype: Option<CacheDtype>| -> (f64, PathBuf) {
        let out = tmp.path().join(name);
        let mut a = args(&data, out.clone(), 2, 6, 1e-3);
        a.init = Some(init.clone());
        a.cache_dtype = dtype;
        a.checkpoint_every = 0;
        train(Stage::Hamlet, &a).expect("train hamlet");
        let state = TrainerState::load(&out).expect("state");
        assert_eq!(state.run.cache_dtype, dtype.unwrap_or_default());
        (state.log[0].loss, out)
    };
    let (full, _) = run("f32", None);
    for dtype in [CacheDtype::F16, CacheDtype::Bf16] {
        let (half, half_dir) = run(&dtype.to_string(), Some(dtype));
        let rel = (half - full).abs() / full.abs();
        // bf16 keeps 8 mantissa bits (relative rounding 2⁻⁹), f16 11.
        assert!(rel < 2e-2, "{dtype}: step-0 loss {half} vs f32's {full}");
        assert_ne!(
            half.to_bits(),
            full.to_bits(),
            "{dtype} left the loss bit-identical"
        );

        let mut resume = args(&data, half_dir, 2, 6, 1e-3);
        resume.init = Some(init.clone());
        resume.resume = true;
        resume.cache_dtype = Some(CacheDtype::F32);
        let err = train(Stage::Hamlet, &resume)
            .expect_err("another cache dtype on resume")
            .to_string();
        assert!(err.contains("--cache-dtype f32"), "{err}");
    }
}

#[test]
fn a_feature_cache_reads_back_bit_for_bit_and_is_keyed_by_backbone_and_data() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let store = tmp.path().join("features");
    let run = |name: &str, init: &Path, feature_cache: Option<&Path>| -> (TrainReport, PathBuf) {
        let out = tmp.path().join(name);
        let mut a = args(&data, out.clone(), 3, 6, 1e-3);
        a.init = Some(init.to_path_buf());
        a.cache_dtype = Some(CacheDtype::F16);
        a.feature_cache = feature_cache.map(Path::to_path_buf);
        a.checkpoint_every = 0;
        (train(Stage::Hamlet, &a).expect("train hamlet"), out)
    };
    let same_run = |a: &Path, b: &Path| {
        let (ta, tb) = (tensors(a), tensors(b));
        assert_eq!(ta.len(), tb.len());
        for (name, t) in &ta {
            assert_eq!(bits(t), bits(&tb[name]), "{name} differs");
        }
        let losses = |d: &Path| -> Vec<u64> {
            let state = TrainerState::load(d).expect("state");
            state.log.iter().map(|l| l.loss.to_bits()).collect()
        };
        assert_eq!(losses(a), losses(b));
    };

    let (plain, plain_dir) = run("plain", &init, None);
    let (first, first_dir) = run("first", &init, Some(&store));
    assert!(plain.cached_frames > 0);
    assert_eq!(first.cached_frames, plain.cached_frames);
    assert_eq!(first.stored_frames, 0, "an empty store has nothing to read");
    let (second, second_dir) = run("second", &init, Some(&store));
    assert_eq!(
        second.stored_frames, second.cached_frames,
        "every frame read back"
    );
    same_run(&plain_dir, &first_dir);
    same_run(&plain_dir, &second_dir);

    // A chunk file that does not read back is computed again, and the run is unchanged.
    let mut files = Vec::new();
    for entry in walk(&store) {
        if entry.extension().is_some_and(|e| e == "safetensors") {
            files.push(entry);
        }
    }
    assert!(!files.is_empty());
    std::fs::write(&files[0], b"not a safetensors file").expect("corrupt a chunk");
    let (repaired, repaired_dir) = run("repaired", &init, Some(&store));
    assert!(repaired.stored_frames < repaired.cached_frames);
    assert!(repaired.stored_frames > 0);
    same_run(&plain_dir, &repaired_dir);

    // Another backbone reads nothing of the first one's.
    let mut other = Checkpoint::load(&init).expect("load init");
    let name = other
        .tensors
        .keys()
        .find(|n| n.starts_with("backbone.eagle_model.vision_model."))
        .cloned()
        .expect("a vision tensor");
    let t = &other.tensors[&name];
    let nudged = (t + 1e-3).expect("nudge");
    other.tensors.insert(name, nudged);
    let other_init = tmp.path().join("other-init");
    other.save(&other_init).expect("save");
    let (fresh, _) = run("other-backbone", &other_init, Some(&store));
    assert_eq!(fresh.stored_frames, 0);

    // A dataset re-recorded in place gets new keys; the untouched one is still read.
    write_dataset(
        &data[1],
        10.0,
        &[synthetic_episode("swap the two cubes", 28, 6.0)],
    )
    .expect("rewrite dataset b");
    let (rerecorded, _) = run("rerecorded", &init, Some(&store));
    assert!(rerecorded.stored_frames > 0);
    assert!(rerecorded.stored_frames < rerecorded.cached_frames);
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).expect("read dir") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            out.extend(walk(&path));
        } else {
            out.push(path);
        }
    }
    out
}

/// `--data-repeat` changes what a pass holds (so the batches and the loss), is stored in the
/// run config, and a resume with other counts or counts that do not fit the data is refused.
#[test]
fn data_repeat_oversamples_and_is_checked() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let run = |name: &str, repeat: Vec<u32>| {
        let out = tmp.path().join(name);
        let mut a = args(&data, out.clone(), 3, 4, 1e-3);
        a.init = Some(init.clone());
        a.data_repeat = repeat;
        a.checkpoint_every = 0;
        train(Stage::Base, &a).map(|r| (r.first_loss, out))
    };
    let (plain, _) = run("plain", Vec::new()).expect("plain run");
    let (ones, _) = run("ones", vec![1, 1]).expect("all ones");
    let (weighted, dir) = run("weighted", vec![1, 5]).expect("weighted run");
    assert_eq!(plain.to_bits(), ones.to_bits(), "1,1 must be the plain run");
    assert!(
        (weighted - plain).abs() > 1e-7,
        "1,5 left the first batches' loss at {weighted}"
    );
    assert_eq!(
        TrainerState::load(&dir).expect("state").run.data_repeat,
        vec![1, 5]
    );

    let mut resume = args(&data, dir.clone(), 3, 4, 1e-3);
    resume.init = Some(init.clone());
    resume.resume = true;
    resume.data_repeat = vec![2, 5];
    let err = train(Stage::Base, &resume)
        .expect_err("other counts on resume")
        .to_string();
    assert!(err.contains("--data-repeat 2,5 (saved: 1,5)"), "{err}");
    resume.data_repeat = Vec::new();
    resume.data = vec![data[0].clone()];
    let err = train(Stage::Base, &resume)
        .expect_err("saved counts that no longer fit the data")
        .to_string();
    assert!(
        err.contains("--data-repeat for 2 --data directories and is resumed with 1"),
        "{err}"
    );

    let err = run("short", vec![3]).expect_err("one count for two directories");
    assert!(
        err.to_string()
            .contains("1 counts for 2 --data directories"),
        "{err}"
    );
    let err = run("zero", vec![0, 1]).expect_err("a zero count");
    assert!(err.to_string().contains("is 0"), "{err}");
}

/// `--trim-end` reads each episode as if recorded that many frames shorter: a run on 24-frame
/// episodes trimmed by 8 is the run on the same episodes recorded 16 frames long, to the bit
/// (statistics kept from the init, which is the one thing the left-out frames could still
/// touch). The counts are stored, checked on resume, and a trim that empties an episode is
/// refused naming it.
#[test]
fn trim_end_reads_episodes_as_recorded_shorter_and_is_checked() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let short = tmp.path().join("pick-16");
    let eps: Vec<_> = (0..2)
        .map(|i| synthetic_episode("pick the cube", 16, i as f32))
        .collect();
    write_dataset(&short, 10.0, &eps).expect("write the shorter recording");
    let run = |name: &str, data: &[PathBuf], trim: Vec<usize>| {
        let out = tmp.path().join(name);
        let mut a = args(data, out.clone(), 3, 4, 1e-3);
        a.init = Some(init.clone());
        a.keep_stats = true;
        a.trim_end = trim;
        a.checkpoint_every = 0;
        train(Stage::Base, &a).map(|r| (r, out))
    };
    let (trimmed, dir) = run("trimmed", &data, vec![8, 0]).expect("trimmed run");
    let (recorded, recorded_dir) =
        run("recorded", &[short, data[1].clone()], Vec::new()).expect("short run");
    let (plain, _) = run("plain", &data, vec![0, 0]).expect("plain run");
    assert_eq!(trimmed.first_loss.to_bits(), recorded.first_loss.to_bits());
    let weights = |d: &Path| std::fs::read(d.join("model.safetensors")).expect("weights");
    assert!(
        weights(&dir) == weights(&recorded_dir),
        "the trimmed run's weights differ from the shorter recording's"
    );
    assert!(
        (trimmed.first_loss - plain.first_loss).abs() > 1e-7,
        "trimming left the first batches' loss at {}",
        plain.first_loss
    );
    assert_eq!(
        TrainerState::load(&dir).expect("state").run.trim_end,
        vec![8, 0]
    );

    let mut resume = args(&data, dir.clone(), 3, 4, 1e-3);
    resume.init = Some(init.clone());
    resume.keep_stats = true;
    resume.resume = true;
    resume.trim_end = vec![4, 0];
    let err = train(Stage::Base, &resume)
        .expect_err("another trim on resume")
        .to_string();
    assert!(err.contains("--trim-end 4,0 (saved: 8,0)"), "{err}");
    resume.trim_end = Vec::new();
    resume.data = vec![data[0].clone()];
    let err = train(Stage::Base, &resume)
        .expect_err("saved counts that no longer fit the data")
        .to_string();
    assert!(
        err.contains("--trim-end for 2 --data directories and is resumed with 1"),
        "{err}"
    );

    let err = run("empty", &data, vec![0, 28])
        .expect_err("a trim as long as an episode")
        .to_string();
    assert!(
        err.contains("episode 0 has 28 frames; trimming 28 from its end would leave none"),
        "{err}"
    );
    let err = run("short", &data, vec![3]).expect_err("one count for two directories");
    assert!(
        err.to_string()
            .contains("--trim-end has 1 counts for 2 --data directories"),
        "{err}"
    );
}

#[test]
fn scene_probes_are_saved_with_their_target_normalization_and_keep_it() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let (pick, swap) = (data[0].clone(), data[1].clone());
    let scene_run = |name: &str, data: &Path, init: &Path| {
        let mut a = args(&[data.to_path_buf()], tmp.path().join(name), 1, 8, 1e-3);
        a.init = Some(init.to_path_buf());
        a.checkpoint_every = 0;
        train(Stage::Scene, &a).expect("train scene");
        let stats = Checkpoint::load(&a.out).expect("load").stats;
        stats
            .scene_target
            .expect("scene_probe.target in stats.json")
    };

    // The expected statistics straight from the episodes `datasets` wrote (population mean and
    // std of [environment_state ‖ state] per dimension, a constant one held at 1e-3).
    let expected = |episodes: &[(usize, f32)]| -> (Vec<f64>, Vec<f64>) {
        let rows: Vec<Vec<f64>> = episodes
            .iter()
            .flat_map(|&(len, tag)| {
                let e = synthetic_episode("any", len, tag);
                (0..len)
                    .map(|f| {
                        e.env_states[f]
                            .iter()
                            .chain(&e.states[f])
                            .map(|&v| v as f64)
                            .collect()
                    })
                    .collect::<Vec<Vec<f64>>>()
            })
            .collect();
        let n = rows.len() as f64;
        let mean: Vec<f64> = (0..6)
            .map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / n)
            .collect();
        let std = (0..6)
            .map(|j| {
                let var = rows.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / n;
                var.sqrt().max(1e-3)
            })
            .collect();
        (mean, std)
    };
    let close = |got: &[f32], want: &[f64]| {
        got.len() == want.len()
            && got
                .iter()
                .zip(want)
                .all(|(&g, &w)| (g as f64 - w).abs() <= 1e-5 * w.abs().max(1.0))
    };

    // A probe made afresh is normalized by its --data.
    let on_pick = scene_run("scene-pick", &pick, &init);
    let (mean, std) = expected(&[(24, 0.0), (24, 1.0)]);
    assert!(
        close(&on_pick.mean, &mean),
        "{:?} vs {mean:?}",
        on_pick.mean
    );
    assert!(close(&on_pick.std, &std), "{:?} vs {std:?}", on_pick.std);
    assert_eq!(on_pick.gripper_offsets, 0.0);
    let fresh_on_swap = scene_run("scene-swap", &swap, &init);
    let (swap_mean, _) = expected(&[(28, 5.0)]);
    assert!(
        close(&fresh_on_swap.mean, &swap_mean),
        "{:?}",
        fresh_on_swap.mean
    );

    // The probe carried into a run on other data keeps the units it was trained in.
    let continued = scene_run(
        "scene-pick-then-swap",
        &swap,
        &tmp.path().join("scene-pick"),
    );
    assert_eq!(continued, on_pick);
    // A later stage carries probes and normalization unchanged.
    let mut a = args(
        std::slice::from_ref(&swap),
        tmp.path().join("base-after-scene"),
        1,
        8,
        1e-3,
    );
    a.init = Some(tmp.path().join("scene-pick"));
    train(Stage::Base, &a).expect("train base");
    let carried = Checkpoint::load(&a.out).expect("load").stats.scene_target;
    assert_eq!(carried.as_ref(), Some(&on_pick));
}

/// `hamlet train hamlet --memory-probe W`: a linear read-out of the memory's current-step output
/// learns the scene target beside the flow-matching loss, and adds to it only that: step 0's
/// flow-matching part is the plain run's loss. The probe is saved (and serves as an ignored
/// extra tensor), a hamlet run without the flag drops it, and the weight is part of the run.
#[test]
fn memory_probe_reads_the_scene_from_the_memory_and_only_adds_to_the_loss() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let hamlet_args = |name: &str, steps: u64, weight: Option<f64>| {
        let mut a = args(&data, tmp.path().join(name), steps, 8, 3e-3);
        a.init = Some(init.clone());
        a.checkpoint_every = 0;
        a.memory_probe = weight;
        a
    };
    let plain = hamlet_args("plain", 1, None);
    let (one, trained) = (
        hamlet_args("probe-1", 1, Some(1.0)),
        hamlet_args("probe-80", 80, Some(1.0)),
    );
    for a in [&plain, &one, &trained] {
        train(Stage::Hamlet, a).expect("train hamlet");
    }
    let step0 = |dir: &Path| TrainerState::load(dir).expect("state").log[0].clone();
    let (p0, q0) = (step0(&plain.out), step0(&one.out));
    let flow = q0.metrics["flow_loss"];
    assert!(
        (flow - p0.loss).abs() <= 1e-6 * p0.loss,
        "the probe moved the flow-matching loss: {flow} against {}",
        p0.loss
    );
    // The probe's error is on top: W × its mean squared error (normalized units, so about 1
    // before training).
    let rmse = q0.metrics["memory_probe_rmse"];
    assert!(
        ((q0.loss - flow) - rmse * rmse).abs() <= 1e-4 * q0.loss,
        "loss {} = flow {flow} + {rmse}²?",
        q0.loss
    );

    // Made for [environment_state ‖ state] = 2 + 4 values from n_m moment rows of d = 64; the
    // backbone stays frozen; the read-out's error on fixed batches falls.
    let t = tensors(&trained.out);
    let n_m = small_config().hamlet.moment_tokens;
    assert_eq!(t["memory_probe.bias"].dims(), [6]);
    assert_eq!(t["memory_probe.weight"].dims(), [6, n_m * 64]);
    assert_frozen(Stage::Hamlet, &tensors(&init), &t);
    // Its target's normalization is not stored as the scene probes' (`scene_probe.target`):
    // the normalization is the init's, unchanged.
    let stats = |dir: &Path| std::fs::read_to_string(dir.join("stats.json")).expect("stats.json");
    assert_eq!(stats(&trained.out), stats(&init));
    assert_eq!(
        TrainerState::load(&trained.out)
            .expect("state")
            .run
            .memory_probe,
        1.0
    );
    let before = evaluate(Stage::Hamlet, &one.out, &data, 4, 8, 99).expect("eval one step");
    let after = evaluate(Stage::Hamlet, &trained.out, &data, 4, 8, 99).expect("eval trained");
    eprintln!(
        "memory probe: eval loss {:.4} → {:.4}, metrics {:?} → {:?}",
        before.loss, after.loss, before.metrics, after.metrics
    );
    assert!(
        after.metrics["memory_probe_rmse"] < 0.7 * before.metrics["memory_probe_rmse"],
        "{:?} → {:?}",
        before.metrics,
        after.metrics
    );
    assert!(after.metrics["flow_loss"] < before.metrics["flow_loss"]);
    serve_two_steps(&trained.out, MemoryMode::Hamlet);
    // A copy without the run's trainer_state.json (as `--keep-checkpoints` writes them) has no
    // weight: it evaluates as a plain hamlet checkpoint, the probe carried but not read.
    let copy = tmp.path().join("probe-80-copy");
    Checkpoint::load(&trained.out)
        .expect("load")
        .save(&copy)
        .expect("copy");
    let plain_eval = evaluate(Stage::Hamlet, &copy, &data, 4, 8, 99).expect("eval copy");
    assert!(plain_eval.metrics.is_empty(), "{:?}", plain_eval.metrics);
    assert!((plain_eval.loss - after.metrics["flow_loss"]).abs() <= 1e-5 * plain_eval.loss);

    // Fine-tuned without the flag, the probe is dropped rather than carried unread.
    let mut again = args(&data, tmp.path().join("unprobed"), 1, 8, 1e-3);
    again.init = Some(trained.out.clone());
    again.checkpoint_every = 0;
    train(Stage::Hamlet, &again).expect("train hamlet from a probed run");
    assert!(!tensors(&again.out)
        .keys()
        .any(|k| k.starts_with("memory_probe.")));

    // Another weight on resume, another stage, a negative weight: refused, by name.
    let mut resumed = hamlet_args("probe-80", 80, Some(0.5));
    resumed.resume = true;
    let err = train(Stage::Hamlet, &resumed)
        .expect_err("weight changed")
        .to_string();
    assert!(err.contains("--memory-probe 0.5"), "{err}");
    let err = train(Stage::Base, &hamlet_args("probe-base", 1, Some(1.0)))
        .expect_err("base has no memory")
        .to_string();
    assert!(
        err.contains("--memory-probe") && err.contains("base"),
        "{err}"
    );
    let err = train(Stage::Hamlet, &hamlet_args("probe-neg", 1, Some(-1.0)))
        .expect_err("negative")
        .to_string();
    assert!(err.contains("--memory-probe -1"), "{err}");
}

/// `--history-stride S` trains on frames S steps apart (the step-0 loss differs from the
/// default spacing's with everything else the same), stores S in the checkpoint with an
/// actions-per-call that keeps it (the init served whole chunks of 4, which cannot keep
/// entries 2 steps apart), serves with that window, and is checked on resume.
#[test]
fn history_stride_changes_the_window_is_saved_served_and_checked() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let run = |name: &str, stride: Option<usize>| -> Result<(f64, PathBuf), String> {
        let out = tmp.path().join(name);
        let mut a = args(&data, out.clone(), 2, 6, 1e-3);
        a.init = Some(init.clone());
        a.history_stride = stride;
        a.checkpoint_every = 0;
        train(Stage::Hamlet, &a).map_err(|e| e.to_string())?;
        Ok((TrainerState::load(&out).expect("state").log[0].loss, out))
    };
    let (plain, plain_dir) = run("plain", None).expect("default spacing");
    let (strided, dir) = run("strided", Some(2)).expect("stride 2");
    assert_ne!(
        plain.to_bits(),
        strided.to_bits(),
        "stride 2 gave the default spacing's step-0 loss {plain}: the window did not change"
    );
    let plain_cfg = Checkpoint::load(&plain_dir).expect("load").config;
    assert_eq!(plain_cfg.hamlet.history_stride, None);
    assert_eq!(plain_cfg.action_head.actions_per_call, None);
    let cfg = Checkpoint::load(&dir).expect("load").config;
    assert_eq!(cfg.hamlet.history_stride, Some(2));
    assert_eq!(cfg.action_head.actions_per_call, Some(2));
    assert_eq!(
        TrainerState::load(&dir).expect("state").run.history_stride,
        Some(2)
    );
    let policy = Policy::load(&dir, None).expect("serve the strided checkpoint");
    assert_eq!(policy.actions_per_call(), 2);
    let consecutive: Vec<usize> = (0..policy.history_length()).rev().collect();
    assert_eq!(policy.new_memory().offsets(), &consecutive[..]);

    let mut resume = args(&data, dir.clone(), 2, 6, 1e-3);
    resume.init = Some(init.clone());
    resume.resume = true;
    resume.history_stride = Some(4);
    let err = train(Stage::Hamlet, &resume)
        .expect_err("another stride on resume")
        .to_string();
    assert!(err.contains("--history-stride 4 (saved: 2)"), "{err}");
    let err = run("zero", Some(0)).expect_err("stride 0");
    assert!(err.contains("--history-stride 0"), "{err}");
    let mut single = args(&data, tmp.path().join("base"), 2, 6, 1e-3);
    single.init = Some(init.clone());
    single.history_stride = Some(2);
    let err = train(Stage::Base, &single)
        .expect_err("a stride for a single-frame stage")
        .to_string();
    assert!(
        err.contains("--history-stride") && err.contains("base"),
        "{err}"
    );
}

/// `--history-recent 2` adds a frame 2 steps back to the window of frames 4 apart (the
/// horizon of `small_config`): the step-0 loss changes, the checkpoint stores the offset with
/// an actions-per-call that reaches it (2, where the init served whole chunks of 4), serving
/// reads that window, and resume, bad offsets and single-frame stages are refused.
#[test]
fn history_recent_adds_near_frames_is_saved_served_and_checked() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let run = |name: &str, recent: Option<Vec<usize>>| -> Result<(f64, PathBuf), String> {
        let out = tmp.path().join(name);
        let mut a = args(&data, out.clone(), 2, 6, 1e-3);
        a.init = Some(init.clone());
        a.history_recent = recent;
        a.checkpoint_every = 0;
        train(Stage::Hamlet, &a).map_err(|e| e.to_string())?;
        Ok((TrainerState::load(&out).expect("state").log[0].loss, out))
    };
    let (plain, _) = run("plain", None).expect("the paper's window");
    let (mixed, dir) = run("mixed", Some(vec![2])).expect("recent 2");
    assert_ne!(
        plain.to_bits(),
        mixed.to_bits(),
        "a recent frame gave the plain window's step-0 loss {plain}: the window did not change"
    );
    let cfg = Checkpoint::load(&dir).expect("load").config;
    assert_eq!(cfg.hamlet.history_recent, vec![2]);
    assert_eq!(cfg.history_offsets(), vec![8, 4, 2, 0]);
    assert_eq!(cfg.action_head.actions_per_call, Some(2));
    assert_eq!(
        TrainerState::load(&dir).expect("state").run.history_recent,
        vec![2]
    );
    let policy = Policy::load(&dir, None).expect("serve the mixed checkpoint");
    assert_eq!(policy.history_length(), 4);
    assert_eq!(policy.new_memory().offsets(), &[4, 2, 1, 0]);
    // `hamlet model info` shows the window a user will be served.
    let info = |json: bool| -> String {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_hamlet"));
        cmd.args(["model", "info"]).arg(&dir);
        if json {
            cmd.arg("--json");
        }
        let out = cmd.output().expect("run hamlet model info");
        assert!(out.status.success(), "{out:?}");
        String::from_utf8(out.stdout).expect("utf-8")
    };
    assert!(
        info(false).contains("T = 3 steps 4 apart plus −2 steps back"),
        "{}",
        info(false)
    );
    let json: serde_json::Value = serde_json::from_str(&info(true)).expect("model info JSON");
    assert_eq!(json["history_offsets"], serde_json::json!([8, 4, 2, 0]));

    let mut resume = args(&data, dir.clone(), 2, 6, 1e-3);
    resume.init = Some(init.clone());
    resume.resume = true;
    resume.history_recent = Some(vec![1]);
    let err = train(Stage::Hamlet, &resume)
        .expect_err("another offset on resume")
        .to_string();
    assert!(err.contains("--history-recent 1 (saved: 2)"), "{err}");
    let err = run("far", Some(vec![4])).expect_err("an offset at the spacing");
    assert!(
        err.contains("hamlet.history_recent") && err.contains("4 steps back"),
        "{err}"
    );
    let mut single = args(&data, tmp.path().join("base"), 2, 6, 1e-3);
    single.init = Some(init.clone());
    single.history_recent = Some(vec![2]);
    let err = train(Stage::Base, &single)
        .expect_err("recent frames for a single-frame stage")
        .to_string();
    assert!(
        err.contains("--history-recent") && err.contains("base"),
        "{err}"
    );
}

#[test]
fn a_token_merged_tower_trains_scene_and_hamlet_caches_its_tokens_and_serves() {
    // 8-pixel patches on 32² views (16 per view) merged 2×2: the language model sees 4 tokens
    // per view, as small_config's 16-pixel patches give it, through a wider connector.
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let mut cfg = small_config();
    cfg.vision.patch_size = 8;
    cfg.vision.token_merge = 2;
    let mut init = Checkpoint::random_init(&cfg, 11).expect("random init");
    let ds: Vec<LeRobotDataset> = data
        .iter()
        .map(|d| LeRobotDataset::open(d).expect("open"))
        .collect();
    init.stats = hamlet::data::compute_stats(&ds).expect("stats");
    let init_dir = tmp.path().join("init-merge");
    init.save(&init_dir).expect("save init");
    let connector = "backbone.eagle_model.mlp1.0.weight";
    assert_eq!(
        init.tensors[connector].dims(),
        [cfg.language.hidden_size, 4 * cfg.vision.hidden_size]
    );

    let scene = tmp.path().join("scene");
    let mut a = args(&data, scene.clone(), 60, 8, 3e-3);
    a.init = Some(init_dir.clone());
    a.checkpoint_every = 0;
    let report = train(Stage::Scene, &a).expect("train scene");
    assert!(
        report.last_loss < report.first_loss,
        "scene loss {} → {}",
        report.first_loss,
        report.last_loss
    );
    let trained = Checkpoint::load(&scene).expect("load scene");
    assert_eq!(trained.config.vision.token_merge, 2);

    let out = tmp.path().join("hamlet");
    let mut a = args(&data, out.clone(), 20, 8, 3e-3);
    a.init = Some(scene);
    a.checkpoint_every = 0;
    let report = train(Stage::Hamlet, &a).expect("train hamlet");
    assert_eq!(report.cached_frames, 76);
    assert_eq!(report.memory_mode, MemoryMode::Hamlet);
    serve_two_steps(&out, MemoryMode::Hamlet);
}

/// `--ema-decay D`: the checkpoint holds the average of the stepped weights, which is checked
/// against the recurrence computed here in f64 from a plain run's per-step checkpoints (the
/// average does not change what the optimizer does: the stepped weights are that run's, bit
/// for bit); `--resume` continues both; kept copies serve; a decay outside [0, 1) and a
/// resume with another one are refused.
#[test]
fn ema_checkpoints_hold_the_average_of_the_stepped_weights() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let data = datasets(tmp.path());
    let init = init_checkpoint(tmp.path(), &data);
    let steps = 8u64;
    let run = |name: &str, ema: Option<f64>, stop_at: Option<u64>, resume: bool| {
        let out = tmp.path().join(name);
        let mut a = args(&data, out.clone(), steps, 6, 1e-3);
        a.init = Some(init.clone());
        a.ema_decay = ema;
        a.stop_at = stop_at;
        a.resume = resume;
        a.checkpoint_every = 1;
        a.keep_checkpoints = true;
        train(Stage::Hamlet, &a)
            .map(|_| out)
            .map_err(|e| e.to_string())
    };
    let decay = 0.6;
    let plain = run("plain", None, None, false).expect("plain run");
    let averaged = run("ema", Some(decay), None, false).expect("ema run");
    assert!(!plain.join("training_weights.safetensors").exists());
    let stepped = candle_core::safetensors::load(
        averaged.join("training_weights.safetensors"),
        &candle_core::Device::Cpu,
    )
    .expect("training weights");

    let init_t = tensors(&init);
    let (plain_t, ema_t) = (tensors(&plain), tensors(&averaged));
    let per_step: Vec<HashMap<String, Tensor>> = (1..=steps)
        .map(|s| tensors(&hamlet::train::kept_checkpoint_dir(&plain, s)))
        .collect();
    let values = |t: &Tensor| -> Vec<f64> {
        let v = t
            .flatten_all()
            .and_then(|t| t.to_vec1::<f32>())
            .expect("f32");
        v.into_iter().map(f64::from).collect()
    };
    let mut averaged_differs = false;
    for (name, t) in &ema_t {
        if !is_trainable(Stage::Hamlet, name) {
            assert_eq!(bits(t), bits(&init_t[name]), "{name}: frozen tensor moved");
            assert!(!stepped.contains_key(name), "{name} is frozen, not stepped");
            continue;
        }
        assert_eq!(
            bits(&stepped[name]),
            bits(&plain_t[name]),
            "{name}: the average changed the stepped weights"
        );
        // s_0 = θ_0 (the init), s_n = d_n·s_{n−1} + (1 − d_n)·θ_n, d_n = min(D, n / (9 + n)).
        let mut s = values(&init_t[name]);
        for (k, weights) in per_step.iter().enumerate() {
            let n = (k + 1) as f64;
            let d = decay.min(n / (9.0 + n));
            for (s, w) in s.iter_mut().zip(values(&weights[name])) {
                *s = d * *s + (1.0 - d) * w;
            }
        }
        let got = values(t);
        let worst = s
            .iter()
            .zip(&got)
            .map(|(e, g)| (e - g).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-6, "{name}: average off by {worst}");
        averaged_differs |= values(&stepped[name]) != got;
    }
    assert!(
        averaged_differs,
        "no averaged tensor differs from the stepped weights"
    );
    serve_two_steps(
        &hamlet::train::kept_checkpoint_dir(&averaged, 4),
        MemoryMode::Hamlet,
    );

    // Stopped at step 4 and resumed: the same average and stepped weights, bit for bit.
    let split = run("ema-split", Some(decay), Some(4), false).expect("first half");
    run("ema-split", Some(decay), None, true).expect("resumed half");
    let split_stepped = candle_core::safetensors::load(
        split.join("training_weights.safetensors"),
        &candle_core::Device::Cpu,
    )
    .expect("training weights");
    for (name, t) in tensors(&split) {
        assert_eq!(
            bits(&t),
            bits(&ema_t[&name]),
            "{name}: average differs after resume"
        );
    }
    for (name, t) in &split_stepped {
        assert_eq!(
            bits(t),
            bits(&stepped[name]),
            "{name}: stepped weights differ after resume"
        );
    }

    let err = run("ema-split", Some(0.5), None, true).expect_err("another decay on resume");
    assert!(err.contains("--ema-decay 0.5"), "{err}");
    let err = run("ema-one", Some(1.0), None, false).expect_err("decay 1");
    assert!(
        err.contains("--ema-decay 1") && err.contains("[0, 1)"),
        "{err}"
    );
}
