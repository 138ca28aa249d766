//! Normalization statistics of state and action (`stats.json` of a checkpoint directory), over
//! one dataset or several trained together, as the model's [`Stats`].
//!
//! Per dimension: min, max, mean, the population standard deviation (ddof 0, as LeRobot's
//! `compute_stats` uses) and GR00T's 1st/99th percentiles (linear interpolation, numpy's
//! default). Sums run in f64 so 10⁴–10⁵ frames lose no precision; the values per dimension are
//! kept for the percentiles, which is a few MB at this scale.

use crate::model::preprocess::{FeatureStats, Stats};

use super::lerobot::LeRobotDataset;
use super::DataError;

/// Statistics of rows of width `dim` (longer rows are cut to `dim`). With no rows: mean 0,
/// std 1, min −1, max 1, so that normalizing with them is the identity.
pub fn feature_stats<'a>(rows: impl IntoIterator<Item = &'a [f32]>, dim: usize) -> FeatureStats {
    let mut columns: Vec<Vec<f32>> = vec![Vec::new(); dim];
    for r in rows {
        for (c, &x) in columns.iter_mut().zip(r) {
            c.push(x);
        }
    }
    if columns.first().is_none_or(Vec::is_empty) {
        return FeatureStats::identity(dim);
    }
    let (mut mean, mut std, mut min, mut max, mut q01, mut q99) = (
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
    );
    for mut c in columns {
        let n = c.len() as f64;
        let m = c.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var = c.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / n;
        c.sort_by(f32::total_cmp);
        mean.push(m as f32);
        std.push(var.sqrt() as f32);
        min.push(c[0]);
        max.push(c[c.len() - 1]);
        q01.push(quantile(&c, 0.01));
        q99.push(quantile(&c, 0.99));
    }
    FeatureStats {
        mean,
        std,
        min,
        max,
        q01: Some(q01),
        q99: Some(q99),
    }
}

/// Quantile `q` of sorted, non-empty values, interpolating linearly between neighbours.
fn quantile(sorted: &[f32], q: f64) -> f32 {
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    let frac = pos - lo as f64;
    (sorted[lo] as f64 * (1.0 - frac) + sorted[hi] as f64 * frac) as f32
}

/// Statistics over every frame of every dataset, weighted by frame (a longer dataset counts
/// more). The datasets must agree on state and action widths.
pub fn compute_stats(datasets: &[LeRobotDataset]) -> Result<Stats, DataError> {
    let first = datasets.first().ok_or_else(|| DataError::Incompatible {
        path: "<no dataset>".into(),
        problem: "normalization statistics need at least one dataset".into(),
    })?;
    let (sd, ad) = (first.state_dim(), first.action_dim());
    for d in &datasets[1..] {
        if d.state_dim() != sd || d.action_dim() != ad {
            return Err(DataError::Incompatible {
                path: d.root().into(),
                problem: format!(
                    "state/action widths {}/{} differ from {}'s {sd}/{ad}",
                    d.state_dim(),
                    d.action_dim(),
                    first.root().display()
                ),
            });
        }
    }
    let frames = || {
        datasets
            .iter()
            .flat_map(|d| d.episodes())
            .flat_map(|ep| (0..ep.len()).map(move |f| (ep, f)))
    };
    Ok(Stats {
        state: feature_stats(frames().map(|(ep, f)| ep.state(f)), sd),
        action: feature_stats(frames().map(|(ep, f)| ep.action(f)), ad),
        scene_target: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn population_statistics_per_dimension() {
        let rows: Vec<Vec<f32>> = vec![
            vec![1.0, -2.0],
            vec![3.0, -2.0],
            vec![5.0, 4.0],
            vec![7.0, 0.0],
        ];
        let s = feature_stats(rows.iter().map(Vec::as_slice), 2);
        assert_eq!(s.mean, vec![4.0, 0.0]);
        // population variance of 1,3,5,7 is 5; of -2,-2,4,0 it is 6
        assert!((s.std[0] - 5f32.sqrt()).abs() < 1e-6);
        assert!((s.std[1] - 6f32.sqrt()).abs() < 1e-6);
        assert_eq!(s.min, vec![1.0, -2.0]);
        assert_eq!(s.max, vec![7.0, 4.0]);
        // numpy.quantile([1,3,5,7], 0.01) = 1.06, 0.99 → 6.94
        let (q01, q99) = (s.q01.unwrap(), s.q99.unwrap());
        assert!((q01[0] - 1.06).abs() < 1e-5 && (q99[0] - 6.94).abs() < 1e-5);
    }

    #[test]
    fn no_rows_give_identity_normalization() {
        let s = feature_stats(std::iter::empty(), 3);
        let stats = Stats {
            state: s.clone(),
            action: s,
            scene_target: None,
        };
        assert_eq!(
            stats.normalize_state(&[0.25, -0.5, 1.0]),
            vec![0.25, -0.5, 1.0]
        );
    }
}
