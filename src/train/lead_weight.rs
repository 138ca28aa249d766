//! `hamlet train --lead-weight N:W`: the first N actions of every chunk weigh W times the others
//! in the flow-matching loss.
//!
//! Why: a server answering `--actions-per-call K` executes only the first K of the 16 actions it
//! predicts, then plans again; the rest of the chunk is never executed. The later actions are
//! also the less predictable ones, so with equal weights they dominate the loss. Weighting the
//! lead lets the fit spend more of its capacity where the robot acts.
//!
//! The weights are normalized to a mean of 1 over the chunk, so the loss stays on the scale of
//! the unweighted one (and `--lr` keeps its meaning); W = 1 (or N = the horizon) is the plain loss.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// How the loss weighs the leading actions of a chunk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LeadWeight {
    /// Actions at the head of the chunk that get the larger weight (≥ 1).
    pub actions: usize,
    /// Their weight relative to the other actions (> 0; > 1 emphasizes them).
    pub weight: f64,
}

impl LeadWeight {
    /// Per-position weights for a chunk of `horizon` actions, mean 1: `weight · c` for the first
    /// `actions`, `c` after them. Errors name the flag and what was expected.
    pub fn position_weights(&self, horizon: usize) -> Result<Vec<f32>, String> {
        if self.actions == 0 || self.actions > horizon {
            return Err(format!(
                "--lead-weight {self}: the lead must be 1 to the action horizon ({horizon}) actions"
            ));
        }
        let raw: Vec<f64> = (0..horizon)
            .map(|i| if i < self.actions { self.weight } else { 1.0 })
            .collect();
        let mean = raw.iter().sum::<f64>() / horizon as f64;
        Ok(raw.iter().map(|w| (w / mean) as f32).collect())
    }
}

impl FromStr for LeadWeight {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let expected =
            "expected N:W, e.g. 4:3 (the first 4 actions of a chunk weigh 3 times the others)";
        let (n, w) = s
            .split_once(':')
            .ok_or_else(|| format!("{s:?}: {expected}"))?;
        let actions: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("{s:?}: N {n:?} is not a whole number; {expected}"))?;
        let weight: f64 = w
            .trim()
            .parse()
            .map_err(|_| format!("{s:?}: W {w:?} is not a number; {expected}"))?;
        if actions == 0 {
            return Err(format!("{s:?}: N must be at least 1; {expected}"));
        }
        if !(weight.is_finite() && weight > 0.0) {
            return Err(format!("{s:?}: W must be a finite number > 0; {expected}"));
        }
        Ok(LeadWeight { actions, weight })
    }
}

impl fmt::Display for LeadWeight {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.actions, self.weight)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_prints_n_colon_w() {
        let lw: LeadWeight = "4:3".parse().unwrap();
        assert_eq!(
            lw,
            LeadWeight {
                actions: 4,
                weight: 3.0
            }
        );
        assert_eq!(lw.to_string(), "4:3");
        assert_eq!(" 2 : 0.5 ".parse::<LeadWeight>().unwrap().weight, 0.5);
    }

    #[test]
    fn rejects_malformed_values_naming_what_was_expected() {
        for (bad, says) in [
            ("4", "expected N:W"),
            ("x:3", "not a whole number"),
            ("4:y", "not a number"),
            ("0:3", "at least 1"),
            ("4:0", "> 0"),
            ("4:-2", "> 0"),
            ("4:inf", "finite"),
        ] {
            let err = bad.parse::<LeadWeight>().unwrap_err();
            assert!(err.contains(says), "{bad}: {err}");
        }
    }

    #[test]
    fn weights_have_mean_one_and_the_lead_weighs_w_times_the_rest() {
        // 4 of 16 at 3: raw sum 4·3 + 12 = 24, mean 1.5 → 2 for the lead, 2/3 after it.
        let w = LeadWeight {
            actions: 4,
            weight: 3.0,
        }
        .position_weights(16)
        .unwrap();
        assert_eq!(w.len(), 16);
        for (i, v) in w.iter().enumerate() {
            let want = if i < 4 { 2.0 } else { 2.0 / 3.0 };
            assert!((v - want).abs() < 1e-6, "position {i}: {v} against {want}");
        }
    }

    #[test]
    fn weight_one_or_the_whole_chunk_is_the_plain_loss() {
        for lw in [
            LeadWeight {
                actions: 4,
                weight: 1.0,
            },
            LeadWeight {
                actions: 16,
                weight: 5.0,
            },
        ] {
            assert!(lw
                .position_weights(16)
                .unwrap()
                .iter()
                .all(|&v| (v - 1.0).abs() < 1e-6));
        }
    }

    #[test]
    fn a_lead_longer_than_the_chunk_is_an_error() {
        let err = LeadWeight {
            actions: 17,
            weight: 2.0,
        }
        .position_weights(16)
        .unwrap_err();
        assert!(
            err.contains("--lead-weight 17:2") && err.contains("(16)"),
            "{err}"
        );
    }
}
