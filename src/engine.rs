//! The compute engine: a bounded queue in front of dedicated std threads that run the policy,
//! off the async runtime (a forward pass would otherwise stall every connection).
//!
//! Callers [`Engine::submit`] a step over a channel and await a oneshot reply. A worker takes the
//! first waiting job, then whatever else is already waiting up to `max_batch`, and steps them
//! in one [`Policy::step`] call (batching across episodes; it never waits for a batch to fill,
//! so a lone request pays no batching delay). A full queue is refused at once
//! ([`EngineError::QueueFull`], `RESOURCE_EXHAUSTED`) rather than growing latency without bound.
//! Queue time, batch size and peak step memory are measured here.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tokio::sync::oneshot;

use crate::metrics::alloc::PeakWindow;
use crate::metrics::Metrics;
use crate::model::policy::{Policy, PolicyError, StepInput, StepOutput};
use crate::session::EpisodeMemory;

/// What the engine needs from a model: step a batch of episodes, advancing their memories in
/// place only on success. [`Policy`] is the real one; tests substitute slow or failing fakes.
pub trait BatchStep: Send + Sync + 'static {
    fn step_batch(
        &self,
        inputs: &[StepInput],
        memories: &mut [EpisodeMemory],
    ) -> Result<Vec<StepOutput>, PolicyError>;
}

impl BatchStep for Policy {
    fn step_batch(
        &self,
        inputs: &[StepInput],
        memories: &mut [EpisodeMemory],
    ) -> Result<Vec<StepOutput>, PolicyError> {
        self.step(inputs, memories)
    }
}

#[derive(Debug, Clone)]
pub struct EngineConfig {
    /// Steps waiting (not yet computing) at most; more are refused.
    pub queue_depth: usize,
    /// Episodes stepped together at most.
    pub max_batch: usize,
    /// Compute threads, each taking whole batches.
    pub threads: usize,
}

impl Default for EngineConfig {
    fn default() -> Self {
        EngineConfig {
            queue_depth: 64,
            max_batch: 8,
            threads: 1,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error(
        "the compute queue is full ({depth} steps waiting); retry later or lower the request rate"
    )]
    QueueFull { depth: usize },
    #[error("the compute engine has stopped")]
    Stopped,
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error("the policy panicked while stepping: {0}")]
    Panicked(String),
}

/// A step's result with what the engine measured about it.
#[derive(Debug)]
pub struct Stepped {
    pub output: StepOutput,
    /// The memory after this step, to be committed to the store.
    pub memory: EpisodeMemory,
    /// From submission to the start of the batch.
    pub queue_time: Duration,
    pub batch_size: usize,
}

struct Job {
    input: StepInput,
    memory: EpisodeMemory,
    enqueued: Instant,
    reply: oneshot::Sender<Result<Stepped, EngineError>>,
}

/// Handle to the queue; dropping the last handle lets the workers finish the queue and exit.
pub struct Engine {
    tx: Option<SyncSender<Job>>,
    depth: usize,
    workers: Vec<JoinHandle<()>>,
}

impl Engine {
    pub fn start(
        model: Arc<dyn BatchStep>,
        cfg: EngineConfig,
        metrics: Arc<Metrics>,
    ) -> std::io::Result<Self> {
        let depth = cfg.queue_depth.max(1);
        let (tx, rx) = sync_channel::<Job>(depth);
        let rx = Arc::new(Mutex::new(rx));
        let mut workers = Vec::new();
        for i in 0..cfg.threads.max(1) {
            let (model, rx, metrics) = (model.clone(), rx.clone(), metrics.clone());
            let max_batch = cfg.max_batch.max(1);
            workers.push(
                std::thread::Builder::new()
                    .name(format!("hamlet-compute-{i}"))
                    .spawn(move || worker(model.as_ref(), &rx, max_batch, &metrics))?,
            );
        }
        Ok(Engine {
            tx: Some(tx),
            depth,
            workers,
        })
    }

    /// Queues one step and waits for it. Refuses at once when the queue is full.
    pub async fn submit(
        &self,
        input: StepInput,
        memory: EpisodeMemory,
    ) -> Result<Stepped, EngineError> {
        let tx = self.tx.as_ref().ok_or(EngineError::Stopped)?;
        let (reply, rx) = oneshot::channel();
        let job = Job {
            input,
            memory,
            enqueued: Instant::now(),
            reply,
        };
        match tx.try_send(job) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => return Err(EngineError::QueueFull { depth: self.depth }),
            Err(TrySendError::Disconnected(_)) => return Err(EngineError::Stopped),
        }
        // If the caller is cancelled here, the worker still computes the step and its reply is
        // dropped; the store then never sees a commit, which is the right outcome.
        rx.await.map_err(|_| EngineError::Stopped)?
    }

    /// Closes the queue and waits for the workers to finish what was queued.
    pub fn shutdown(mut self) {
        self.tx.take();
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

fn worker(model: &dyn BatchStep, rx: &Mutex<Receiver<Job>>, max_batch: usize, metrics: &Metrics) {
    loop {
        let mut batch = Vec::with_capacity(max_batch);
        {
            // One worker at a time collects a batch; the others wait for the lock, not the CPU.
            let rx = rx.lock().unwrap_or_else(|p| p.into_inner());
            match rx.recv() {
                Ok(job) => batch.push(job),
                Err(_) => return,
            }
            while batch.len() < max_batch {
                match rx.try_recv() {
                    Ok(job) => batch.push(job),
                    Err(TryRecvError::Empty) | Err(TryRecvError::Disconnected) => break,
                }
            }
        }
        run_batch(model, batch, metrics);
    }
}

fn run_batch(model: &dyn BatchStep, batch: Vec<Job>, metrics: &Metrics) {
    // Callers that gave up (client disconnected) need no compute.
    let batch: Vec<Job> = batch.into_iter().filter(|j| !j.reply.is_closed()).collect();
    if batch.is_empty() {
        return;
    }
    let started = Instant::now();
    let n = batch.len();
    let mut inputs = Vec::with_capacity(n);
    let mut memories = Vec::with_capacity(n);
    let mut meta = Vec::with_capacity(n);
    for job in batch {
        inputs.push(job.input);
        memories.push(job.memory);
        meta.push((started.saturating_duration_since(job.enqueued), job.reply));
    }
    let window = PeakWindow::start();
    let result = guarded_step(model, &inputs, &mut memories);
    if let Some(peak) = window.peak_above_baseline() {
        metrics.peak_memory.observe(peak as f64);
    }
    metrics.batch_size.observe(n as f64);
    match result {
        Ok(outputs) if outputs.len() == n => {
            for ((output, memory), (queue_time, reply)) in
                outputs.into_iter().zip(memories).zip(meta)
            {
                let _ = reply.send(Ok(Stepped {
                    output,
                    memory,
                    queue_time,
                    batch_size: n,
                }));
            }
        }
        Ok(outputs) => {
            let msg = format!(
                "the policy returned {} outputs for a batch of {n}",
                outputs.len()
            );
            for (_, reply) in meta {
                let _ = reply.send(Err(EngineError::Panicked(msg.clone())));
            }
        }
        Err(e) if n == 1 => {
            if let Some((_, reply)) = meta.into_iter().next() {
                let _ = reply.send(Err(e));
            }
        }
        Err(e) => {
            // One bad episode must not fail its batch mates: step each alone. The memories are
            // untouched because the batched call failed.
            tracing::warn!(error = %e, batch = n, "batched step failed; stepping episodes one by one");
            for ((input, memory), (queue_time, reply)) in inputs.into_iter().zip(memories).zip(meta)
            {
                let mut one = [memory];
                let result = guarded_step(model, std::slice::from_ref(&input), &mut one);
                let [memory] = one;
                let reply_value = match result {
                    Ok(mut outs) if outs.len() == 1 => match outs.pop() {
                        Some(output) => Ok(Stepped {
                            output,
                            memory,
                            queue_time,
                            batch_size: 1,
                        }),
                        None => Err(EngineError::Panicked(
                            "the policy returned no output".into(),
                        )),
                    },
                    Ok(outs) => Err(EngineError::Panicked(format!(
                        "the policy returned {} outputs for 1 input",
                        outs.len()
                    ))),
                    Err(e) => Err(e),
                };
                let _ = reply.send(reply_value);
            }
        }
    }
}

fn guarded_step(
    model: &dyn BatchStep,
    inputs: &[StepInput],
    memories: &mut [EpisodeMemory],
) -> Result<Vec<StepOutput>, EngineError> {
    match catch_unwind(AssertUnwindSafe(|| model.step_batch(inputs, memories))) {
        Ok(r) => r.map_err(EngineError::Policy),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            tracing::error!(panic = %msg, "policy step panicked");
            Err(EngineError::Panicked(msg))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::test_info;
    use crate::model::policy::StageTimes;
    use candle_core::{Device, Tensor};

    /// Sleeps, then answers `[seed as f32]` and pushes one entry; fails for seed 13.
    struct Fake(Duration);

    impl BatchStep for Fake {
        fn step_batch(
            &self,
            inputs: &[StepInput],
            memories: &mut [EpisodeMemory],
        ) -> Result<Vec<StepOutput>, PolicyError> {
            std::thread::sleep(self.0);
            if let Some(index) = inputs.iter().position(|i| i.noise_seed == 13) {
                return Err(PolicyError::Input {
                    index,
                    message: "unlucky".into(),
                });
            }
            if inputs.iter().any(|i| i.noise_seed == 99) {
                panic!("boom");
            }
            for m in memories.iter_mut() {
                m.push(
                    Tensor::zeros(2, candle_core::DType::F32, &Device::Cpu)
                        .map_err(PolicyError::Model)?,
                );
            }
            Ok(inputs
                .iter()
                .map(|i| StepOutput {
                    actions: vec![i.noise_seed as f32],
                    timing: StageTimes::default(),
                })
                .collect())
        }
    }

    fn input(seed: u64) -> StepInput {
        StepInput {
            images: vec![],
            state: vec![],
            tokens: vec![],
            noise_seed: seed,
        }
    }

    fn engine(delay_ms: u64, cfg: EngineConfig) -> (Arc<Engine>, Arc<Metrics>) {
        let m = Arc::new(Metrics::new(&test_info()).unwrap());
        (
            Arc::new(
                Engine::start(
                    Arc::new(Fake(Duration::from_millis(delay_ms))),
                    cfg,
                    m.clone(),
                )
                .unwrap(),
            ),
            m,
        )
    }

    #[tokio::test]
    async fn steps_batch_and_fall_back_per_episode() {
        let (e, m) = engine(
            20,
            EngineConfig {
                queue_depth: 16,
                max_batch: 8,
                threads: 1,
            },
        );
        let mut handles = Vec::new();
        for seed in [1u64, 2, 13, 4, 5] {
            let e = e.clone();
            handles.push(tokio::spawn(async move {
                e.submit(input(seed), EpisodeMemory::new(2)).await
            }));
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
        let mut ok = 0;
        for (h, seed) in handles.into_iter().zip([1u64, 2, 13, 4, 5]) {
            match h.await.unwrap() {
                Ok(s) => {
                    assert_eq!(s.output.actions, vec![seed as f32]);
                    assert_eq!(s.memory.filled(), 1);
                    ok += 1;
                }
                Err(EngineError::Policy(PolicyError::Input { .. })) => assert_eq!(seed, 13),
                Err(other) => panic!("{other}"),
            }
        }
        assert_eq!(ok, 4);
        // The first job runs alone; the others queue behind it and share batches.
        assert!(
            m.batch_size.get_sample_count() < 5 + 4,
            "{}",
            m.batch_size.get_sample_count()
        );
        assert!(m.batch_size.get_sample_sum() >= 5.0);
    }

    #[tokio::test]
    async fn full_queue_is_refused_and_panics_are_contained() {
        let (e, _) = engine(
            100,
            EngineConfig {
                queue_depth: 1,
                max_batch: 1,
                threads: 1,
            },
        );
        let e1 = e.clone();
        let first = tokio::spawn(async move { e1.submit(input(99), EpisodeMemory::new(1)).await });
        tokio::time::sleep(Duration::from_millis(20)).await; // first is computing
        let e2 = e.clone();
        let second = tokio::spawn(async move { e2.submit(input(2), EpisodeMemory::new(1)).await });
        tokio::time::sleep(Duration::from_millis(20)).await; // second waits in the queue
        let third = e.submit(input(3), EpisodeMemory::new(1)).await;
        assert!(
            matches!(third, Err(EngineError::QueueFull { depth: 1 })),
            "{third:?}"
        );
        assert!(
            matches!(first.await.unwrap(), Err(EngineError::Panicked(m)) if m.contains("boom"))
        );
        let second = second.await.unwrap().unwrap();
        assert!(second.queue_time >= Duration::from_millis(30));
        // The worker survived the panic.
        assert!(e.submit(input(4), EpisodeMemory::new(1)).await.is_ok());
    }
}
