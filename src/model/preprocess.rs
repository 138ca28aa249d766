//! Data around the model: camera images to the backbone's input, and the state/action
//! normalization statistics of `stats.json`.
//!
//! Both are pure functions of their inputs so the server, the trainer and the dataset recorder
//! apply exactly the same transforms.

use std::path::Path;

use image::imageops::{self, FilterType};
use image::{ImageBuffer, Rgb};
use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error)]
pub enum PreprocessError {
    #[error("image size {height}x{width} is empty: expected at least 1x1 pixels")]
    EmptyImage { height: u32, width: u32 },
    #[error(
        "image data has {found} bytes: expected {expected} (height {height} x width {width} x 3 channels, HWC RGB8)"
    )]
    ByteLength {
        expected: usize,
        found: usize,
        height: u32,
        width: u32,
    },
    #[error("resize target must be at least 1 pixel, got {0}")]
    EmptyTarget(usize),
    #[error("stats.json: {0}")]
    StatsJson(String),
    #[error("stats.json: \"{key}\".{field} has {found} values, expected {expected} ({what})")]
    StatsLength {
        key: &'static str,
        field: &'static str,
        expected: usize,
        found: usize,
        what: &'static str,
    },
    #[error("stats.json: \"{key}\".{field}[{index}] is not finite ({value})")]
    StatsNotFinite {
        key: &'static str,
        field: &'static str,
        index: usize,
        value: f32,
    },
    #[error("stats.json: \"{key}\".std[{index}] is {value}: expected a std > 0")]
    StatsStdNotPositive {
        key: &'static str,
        index: usize,
        value: f32,
    },
    #[error(
        "stats.json: \"{key}\".gripper_offsets is {value}: expected a clip radius ≥ 0 (0: no offsets)"
    )]
    StatsRadiusInvalid { key: &'static str, value: f32 },
    #[error("cannot read {path}: {cause}")]
    Io { path: String, cause: std::io::Error },
}

/// HWC uint8 RGB → HWC f32 in 0..1 at `target`×`target`, the layout the backbone takes
/// (`[B, V, H, W, 3]`; the backbone applies SigLIP's `(x − 0.5) / 0.5` itself).
///
/// An image already at `target`×`target` is only rescaled to 0..1, so a client that sends the
/// advertised camera size gets bit-exact inputs. Otherwise it is resized with
/// [`FilterType::Triangle`] (bilinear) in f32: on a downscale the `image` crate widens the
/// triangle's support by the scale ratio, which makes it an antialiased area filter like PIL's
/// bilinear used by GR00T/LeRobot preprocessing, without Lanczos's ringing or its cost, and
/// resizing in f32 avoids rounding to 8 bits twice. A non-square image is resized to the square
/// exactly (its aspect ratio changes) rather than centre-cropped, so no part of the scene — the
/// gripper at a wrist camera's edge, say — is silently cut away; train and serve with the same
/// camera geometry.
pub fn rgb8_to_input(
    data: &[u8],
    height: u32,
    width: u32,
    target: usize,
) -> Result<Vec<f32>, PreprocessError> {
    if height == 0 || width == 0 {
        return Err(PreprocessError::EmptyImage { height, width });
    }
    if target == 0 {
        return Err(PreprocessError::EmptyTarget(target));
    }
    let expected = height as usize * width as usize * 3;
    if data.len() != expected {
        return Err(PreprocessError::ByteLength {
            expected,
            found: data.len(),
            height,
            width,
        });
    }
    let scaled: Vec<f32> = data.iter().map(|&b| b as f32 / 255.0).collect();
    if height as usize == target && width as usize == target {
        return Ok(scaled);
    }
    let target_u32 = u32::try_from(target).map_err(|_| PreprocessError::EmptyTarget(target))?;
    let image: ImageBuffer<Rgb<f32>, Vec<f32>> = ImageBuffer::from_raw(width, height, scaled)
        .ok_or(PreprocessError::ByteLength {
            expected,
            found: data.len(),
            height,
            width,
        })?;
    let resized = imageops::resize(&image, target_u32, target_u32, FilterType::Triangle);
    Ok(resized
        .into_raw()
        .into_iter()
        .map(|v| v.clamp(0.0, 1.0))
        .collect())
}

/// Statistics of one feature over the training set, as LeRobot/GR00T write them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureStats {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
    pub min: Vec<f32>,
    pub max: Vec<f32>,
    /// GR00T also writes 1st/99th percentiles; kept when present, unused by min-max.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q01: Option<Vec<f32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q99: Option<Vec<f32>>,
}

impl FeatureStats {
    /// mean 0, std 1, min −1, max 1: normalizing with these is the identity.
    pub fn identity(dim: usize) -> Self {
        FeatureStats {
            mean: vec![0.0; dim],
            std: vec![1.0; dim],
            min: vec![-1.0; dim],
            max: vec![1.0; dim],
            q01: None,
            q99: None,
        }
    }

    fn check(
        &self,
        key: &'static str,
        dim: usize,
        what: &'static str,
    ) -> Result<(), PreprocessError> {
        let fields: [(&'static str, Option<&Vec<f32>>); 6] = [
            ("min", Some(&self.min)),
            ("max", Some(&self.max)),
            ("mean", Some(&self.mean)),
            ("std", Some(&self.std)),
            ("q01", self.q01.as_ref()),
            ("q99", self.q99.as_ref()),
        ];
        for (field, values) in fields {
            let Some(values) = values else { continue };
            if values.len() != dim {
                return Err(PreprocessError::StatsLength {
                    key,
                    field,
                    expected: dim,
                    found: values.len(),
                    what,
                });
            }
            if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(PreprocessError::StatsNotFinite {
                    key,
                    field,
                    index,
                    value,
                });
            }
        }
        Ok(())
    }
}

/// `stats.json`: `{"observation.state": {mean, std, min, max}, "action": {…}}`; other keys of a
/// LeRobot stats file (images, timestamps) are ignored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    #[serde(rename = "observation.state")]
    pub state: FeatureStats,
    pub action: FeatureStats,
    /// The normalization the checkpoint's `scene_probe.*` tensors were trained against; written
    /// by `hamlet train scene`, absent from checkpoints without probes (and from those written
    /// before it was stored). Serving never reads it.
    #[serde(
        rename = "scene_probe.target",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub scene_target: Option<SceneTargetStats>,
}

/// Per-dimension mean and std of the scene stage's regression target
/// `[environment_state ‖ state ‖ gripper offsets]`, and the offsets' clip radius (0: none),
/// which together fix what the probes' outputs mean.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneTargetStats {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
    pub gripper_offsets: f32,
}

impl SceneTargetStats {
    fn check(&self) -> Result<(), PreprocessError> {
        if self.std.len() != self.mean.len() {
            return Err(PreprocessError::StatsLength {
                key: SCENE_TARGET_KEY,
                field: "std",
                expected: self.mean.len(),
                found: self.std.len(),
                what: "the length of its mean",
            });
        }
        let fields = [("mean", &self.mean), ("std", &self.std)];
        for (field, values) in fields {
            if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(PreprocessError::StatsNotFinite {
                    key: SCENE_TARGET_KEY,
                    field,
                    index,
                    value,
                });
            }
        }
        // The radius decides whether the probes' targets include the gripper offsets and how
        // they were clipped; a negative one describes no run (JSON cannot carry NaN, but a
        // value built in code can).
        if !(self.gripper_offsets.is_finite() && self.gripper_offsets >= 0.0) {
            return Err(PreprocessError::StatsRadiusInvalid {
                key: SCENE_TARGET_KEY,
                value: self.gripper_offsets,
            });
        }
        // A zero std would divide every target of that dimension by zero.
        match self.std.iter().enumerate().find(|(_, &v)| v <= 0.0) {
            Some((index, &value)) => Err(PreprocessError::StatsStdNotPositive {
                key: SCENE_TARGET_KEY,
                index,
                value,
            }),
            None => Ok(()),
        }
    }
}

const STATE_KEY: &str = "observation.state";
const ACTION_KEY: &str = "action";
const SCENE_TARGET_KEY: &str = "scene_probe.target";

impl Stats {
    /// min −1, max 1 everywhere, so normalization is the identity: for random-init checkpoints
    /// that have no training data behind them.
    pub fn identity(state_dim: usize, action_dim: usize) -> Self {
        Stats {
            state: FeatureStats::identity(state_dim),
            action: FeatureStats::identity(action_dim),
            scene_target: None,
        }
    }

    /// Parses and checks that each key's fields agree in length (against `min`'s length).
    pub fn from_json(text: &str) -> Result<Self, PreprocessError> {
        let stats: Stats =
            serde_json::from_str(text).map_err(|e| PreprocessError::StatsJson(e.to_string()))?;
        stats
            .state
            .check(STATE_KEY, stats.state.min.len(), "the length of its min")?;
        stats
            .action
            .check(ACTION_KEY, stats.action.min.len(), "the length of its min")?;
        if let Some(t) = &stats.scene_target {
            t.check()?;
        }
        Ok(stats)
    }

    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, PreprocessError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|cause| PreprocessError::Io {
            path: path.display().to_string(),
            cause,
        })?;
        Self::from_json(&text)
    }

    pub fn to_json(&self) -> Result<String, PreprocessError> {
        serde_json::to_string_pretty(self).map_err(|e| PreprocessError::StatsJson(e.to_string()))
    }

    /// Checks every field against the embodiment's dimensions; call once at load time so that
    /// [`Stats::normalize_state`] and [`Stats::denormalize_action`] never see a mismatch.
    pub fn validate(&self, state_dim: usize, action_dim: usize) -> Result<(), PreprocessError> {
        self.state
            .check(STATE_KEY, state_dim, "embodiment.state_dim")?;
        self.action
            .check(ACTION_KEY, action_dim, "embodiment.action_dim")
    }

    pub fn state_dim(&self) -> usize {
        self.state.min.len()
    }

    pub fn action_dim(&self) -> usize {
        self.action.min.len()
    }

    /// GR00T's min-max normalization to [-1, 1]: `2 (x − min) / (max − min) − 1`, and 0 where
    /// `max == min` (a constant dimension carries no information). Like GR00T, values outside the
    /// training range are not clipped. Dimensions beyond the stats (impossible after
    /// [`Stats::validate`]) pass through unchanged.
    pub fn normalize_state(&self, state: &[f32]) -> Vec<f32> {
        state
            .iter()
            .enumerate()
            .map(
                |(i, &x)| match (self.state.min.get(i), self.state.max.get(i)) {
                    (Some(&lo), Some(&hi)) if hi != lo => 2.0 * (x - lo) / (hi - lo) - 1.0,
                    (Some(_), Some(_)) => 0.0,
                    _ => x,
                },
            )
            .collect()
    }

    /// Inverse of the min-max normalization for actions: `(y + 1) / 2 · (max − min) + min`,
    /// which maps a constant dimension back to its `min`.
    pub fn denormalize_action(&self, action: &[f32]) -> Vec<f32> {
        action
            .iter()
            .enumerate()
            .map(
                |(i, &y)| match (self.action.min.get(i), self.action.max.get(i)) {
                    (Some(&lo), Some(&hi)) => (y + 1.0) / 2.0 * (hi - lo) + lo,
                    _ => y,
                },
            )
            .collect()
    }

    /// The forward transform for actions (training targets), the inverse of
    /// [`Stats::denormalize_action`] wherever `max != min`.
    pub fn normalize_action(&self, action: &[f32]) -> Vec<f32> {
        action
            .iter()
            .enumerate()
            .map(
                |(i, &x)| match (self.action.min.get(i), self.action.max.get(i)) {
                    (Some(&lo), Some(&hi)) if hi != lo => 2.0 * (x - lo) / (hi - lo) - 1.0,
                    (Some(_), Some(_)) => 0.0,
                    _ => x,
                },
            )
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type TestResult = Result<(), PreprocessError>;

    #[test]
    fn same_size_is_only_rescaled() -> TestResult {
        let data: Vec<u8> = (0..4 * 4 * 3).map(|i| (i * 5) as u8).collect();
        let out = rgb8_to_input(&data, 4, 4, 4)?;
        assert_eq!(out.len(), 48);
        assert_eq!(out[0], 0.0);
        assert_eq!(out[1], 5.0 / 255.0);
        assert_eq!(out[47], 235.0 / 255.0);
        Ok(())
    }

    #[test]
    fn resizes_non_square_images_to_the_full_square() -> TestResult {
        // 2 rows x 8 columns: left half black, right half white, red channel only.
        let mut data = vec![0u8; 2 * 8 * 3];
        for y in 0..2 {
            for x in 4..8 {
                data[(y * 8 + x) * 3] = 255;
            }
        }
        let out = rgb8_to_input(&data, 2, 8, 4)?;
        assert_eq!(out.len(), 4 * 4 * 3);
        // Every output row sees both halves (no crop): dark at the left, bright at the right.
        for y in 0..4 {
            let left = out[(y * 4) * 3];
            let right = out[(y * 4 + 3) * 3];
            assert!(left < 0.1 && right > 0.9, "row {y}: {left} {right}");
            assert_eq!(out[(y * 4) * 3 + 1], 0.0);
        }
        // A constant image stays constant through the filter.
        let grey = rgb8_to_input(&[128u8; 100 * 80 * 3], 100, 80, 64)?;
        assert_eq!(grey.len(), 64 * 64 * 3);
        assert!(grey.iter().all(|v| (v - 128.0 / 255.0).abs() < 1e-5));
        Ok(())
    }

    #[test]
    fn byte_length_errors_name_the_expected_length() {
        let err = rgb8_to_input(&[0u8; 10], 2, 2, 4).unwrap_err().to_string();
        assert!(
            err.contains("expected 12") && err.contains("has 10 bytes"),
            "{err}"
        );
        assert!(matches!(
            rgb8_to_input(&[], 0, 2, 4),
            Err(PreprocessError::EmptyImage { .. })
        ));
        assert!(matches!(
            rgb8_to_input(&[0u8; 12], 2, 2, 0),
            Err(PreprocessError::EmptyTarget(0))
        ));
    }

    fn sample_stats() -> Stats {
        let feature = |min: Vec<f32>, max: Vec<f32>| FeatureStats {
            mean: vec![0.0; min.len()],
            std: vec![1.0; min.len()],
            min,
            max,
            q01: None,
            q99: None,
        };
        Stats {
            state: feature(vec![0.0, -2.0, 5.0], vec![1.0, 2.0, 5.0]),
            action: feature(vec![-0.5, 0.0, 3.0], vec![0.5, 10.0, 3.0]),
            scene_target: None,
        }
    }

    #[test]
    fn min_max_normalization_round_trips() -> TestResult {
        let stats = sample_stats();
        assert_eq!(stats.normalize_state(&[0.5, 2.0, 7.0]), vec![0.0, 1.0, 0.0]);
        assert_eq!(
            stats.normalize_state(&[0.0, -2.0, 5.0]),
            vec![-1.0, -1.0, 0.0]
        );
        let action = [0.25f32, 7.5, 3.0];
        let back = stats.denormalize_action(&stats.normalize_action(&action));
        for (a, b) in action.iter().zip(&back) {
            assert!((a - b).abs() < 1e-6, "{action:?} vs {back:?}");
        }
        // A constant dimension maps back to its min from any normalized value.
        assert_eq!(
            stats.denormalize_action(&[1.0, -1.0, 0.7]),
            vec![0.5, 0.0, 3.0]
        );
        let id = Stats::identity(3, 2);
        let close = |a: &[f32], b: &[f32]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6)
        };
        assert!(close(
            &id.normalize_state(&[0.3, -0.7, 1.0]),
            &[0.3, -0.7, 1.0]
        ));
        assert!(close(&id.denormalize_action(&[0.25, -1.0]), &[0.25, -1.0]));
        Ok(())
    }

    #[test]
    fn json_round_trip_and_length_checks() -> TestResult {
        let stats = sample_stats();
        let json = stats.to_json()?;
        assert!(json.contains("\"observation.state\""));
        assert_eq!(Stats::from_json(&json)?, stats);
        stats.validate(3, 3)?;
        let err = stats.validate(4, 3).unwrap_err().to_string();
        assert!(
            err.contains("\"observation.state\".min") && err.contains("3") && err.contains("4"),
            "{err}"
        );
        let err = stats.validate(3, 2).unwrap_err().to_string();
        assert!(
            err.contains("\"action\"") && err.contains("embodiment.action_dim"),
            "{err}"
        );

        let ragged = r#"{"observation.state": {"mean": [0], "std": [1], "min": [0, 1], "max": [1, 2]},
                         "action": {"mean": [0], "std": [1], "min": [0], "max": [1]},
                         "observation.images.table": {"mean": [[[0.5]]]}}"#;
        let err = Stats::from_json(ragged).unwrap_err().to_string();
        assert!(
            err.contains("\"observation.state\".mean has 1 values, expected 2"),
            "{err}"
        );
        let err = Stats::from_json(r#"{"action": {}}"#)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("observation.state") || err.contains("missing field"),
            "{err}"
        );
        Ok(())
    }

    #[test]
    fn the_scene_target_normalization_round_trips_and_is_checked() -> TestResult {
        // Absent: nothing is written, and files without it still load.
        let plain = sample_stats();
        assert!(!plain.to_json()?.contains("scene_probe.target"));
        let mut stats = sample_stats();
        stats.scene_target = Some(SceneTargetStats {
            mean: vec![0.5, -0.25],
            std: vec![0.125, 2.0],
            gripper_offsets: 0.1,
        });
        let json = stats.to_json()?;
        assert!(json.contains("\"scene_probe.target\""), "{json}");
        assert_eq!(Stats::from_json(&json)?, stats);

        let with = |target: &str| {
            format!(
                r#"{{"observation.state": {{"mean": [0], "std": [1], "min": [0], "max": [1]}},
                    "action": {{"mean": [0], "std": [1], "min": [0], "max": [1]}},
                    "scene_probe.target": {target}}}"#
            )
        };
        let refusal = |target: &str| match Stats::from_json(&with(target)) {
            Ok(_) => format!("loaded: {target}"),
            Err(e) => e.to_string(),
        };
        let err = refusal(r#"{"mean": [0, 1], "std": [1], "gripper_offsets": 0}"#);
        assert!(
            err.contains("\"scene_probe.target\".std has 1 values, expected 2"),
            "{err}"
        );
        let err = refusal(r#"{"mean": [0, 1], "std": [1, 0], "gripper_offsets": 0}"#);
        assert!(
            err.contains("\"scene_probe.target\".std[1] is 0") && err.contains("> 0"),
            "{err}"
        );
        let err = refusal(r#"{"mean": [0, 1], "std": [1, 2], "gripper_offsets": -0.1}"#);
        assert!(
            err.contains("\"scene_probe.target\".gripper_offsets is -0.1") && err.contains("≥ 0"),
            "{err}"
        );
        // JSON has no NaN, so a NaN radius can only be built in code; the check still holds.
        let nan_radius = SceneTargetStats {
            mean: vec![0.0],
            std: vec![1.0],
            gripper_offsets: f32::NAN,
        };
        let err = nan_radius.check().unwrap_err().to_string();
        assert!(err.contains("gripper_offsets is NaN"), "{err}");
        Ok(())
    }
}
