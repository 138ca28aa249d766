//! What a finished (or stopped) run reports: the summary line `hamlet train` prints.

use std::path::PathBuf;

use crate::model::config::MemoryMode;

use super::Stage;

/// Seconds per phase of the training steps, summed over the run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseTimes {
    pub forward: f64,
    pub backward: f64,
    pub optimizer: f64,
}

/// What a finished (or stopped) run reports.
#[derive(Debug, Clone)]
pub struct TrainReport {
    pub stage: Stage,
    pub out: PathBuf,
    /// Steps done in total, and in this process.
    pub steps: u64,
    pub steps_this_run: u64,
    pub total_steps: u64,
    pub seconds: f64,
    /// Mean loss of the first and the last ten steps of the whole run.
    pub first_loss: f64,
    pub last_loss: f64,
    pub trainable_parameters: usize,
    /// Frames that went through the frozen backbone into the cache (hamlet, tcl).
    pub cached_frames: usize,
    /// Seconds of `seconds` spent filling that cache (a one-off cost per frame).
    pub cache_seconds: f64,
    /// Of `cached_frames`, those read from `--feature-cache` instead of computed.
    pub stored_frames: usize,
    /// Where the steps' time went (forward includes data loading and the cache fill).
    pub phases: PhaseTimes,
    pub memory_mode: MemoryMode,
}

impl TrainReport {
    pub fn steps_per_second(&self) -> f64 {
        if self.seconds > 0.0 {
            self.steps_this_run as f64 / self.seconds
        } else {
            0.0
        }
    }

    /// Steps per second leaving out the time spent filling the cache: the rate once every
    /// frame is cached.
    pub fn steady_steps_per_second(&self) -> f64 {
        let busy = self.seconds - self.cache_seconds;
        if busy > 0.0 {
            self.steps_this_run as f64 / busy
        } else {
            0.0
        }
    }

    pub fn summary(&self) -> String {
        let cache = if self.cached_frames > 0 {
            format!(
                "; {} frames cached in {:.1} s ({} read from the feature cache; {:.2} steps/s without it)",
                self.cached_frames,
                self.cache_seconds,
                self.stored_frames,
                self.steady_steps_per_second()
            )
        } else {
            String::new()
        };
        format!(
            "trained {} for {} of {} steps ({} this run, {:.2} steps/s, {:.0} s: forward {:.1} s, backward {:.1} s, optimizer {:.1} s): loss {:.4} → {:.4}; {} trainable parameters{cache}; checkpoint {} ({})",
            self.stage,
            self.steps,
            self.total_steps,
            self.steps_this_run,
            self.steps_per_second(),
            self.seconds,
            self.phases.forward,
            self.phases.backward,
            self.phases.optimizer,
            self.first_loss,
            self.last_loss,
            self.trainable_parameters,
            self.out.display(),
            self.memory_mode,
        )
    }
}
