//! Shared by the `server_*` integration tests: a real server on 127.0.0.1:0 with the built-in
//! model, reached through the real client; deterministic observations; a metrics scraper.
#![allow(dead_code)]

use std::sync::{Arc, OnceLock};
use std::time::Duration;

use hamlet::client::{observation, raw_rgb8, PolicyClient};
use hamlet::engine::BatchStep;
use hamlet::model::policy::{Policy, PolicyError, StepInput, StepOutput};
use hamlet::proto::v1::{Observation, PolicyMetadata};
use hamlet::service::server::run_server_with;
use hamlet::service::ServerOptions;
use hamlet::session::EpisodeMemory;
use tokio::net::TcpListener;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

/// The built-in model, built once per test binary.
pub fn policy() -> Arc<Policy> {
    static POLICY: OnceLock<Arc<Policy>> = OnceLock::new();
    POLICY
        .get_or_init(|| Arc::new(Policy::builtin(None).expect("built-in model loads")))
        .clone()
}

/// The built-in model served whole 16-action chunks: its history takes an entry at every call,
/// so `history_filled` counts the calls that advanced the memory (the default, 4 actions per
/// call, fills one entry per 4 calls).
pub fn whole_chunk_policy() -> Arc<Policy> {
    static POLICY: OnceLock<Arc<Policy>> = OnceLock::new();
    POLICY
        .get_or_init(|| {
            let mut p = Policy::builtin(None).expect("built-in model loads");
            let k = p.config().action_head.action_horizon;
            p.set_actions_per_call(k)
                .expect("the whole chunk is always allowed");
            Arc::new(p)
        })
        .clone()
}

/// The real policy, each batch delayed first: keeps calls in flight long enough to observe.
pub struct Slow(pub Arc<Policy>, pub Duration);

impl BatchStep for Slow {
    fn step_batch(
        &self,
        inputs: &[StepInput],
        memories: &mut [EpisodeMemory],
    ) -> Result<Vec<StepOutput>, PolicyError> {
        std::thread::sleep(self.1);
        self.0.step(inputs, memories)
    }
}

pub struct TestServer {
    pub addr: std::net::SocketAddr,
    pub metrics_addr: std::net::SocketAddr,
    shutdown: Option<oneshot::Sender<()>>,
    handle: Option<JoinHandle<anyhow::Result<()>>>,
}

impl TestServer {
    pub async fn start(opts: ServerOptions) -> TestServer {
        let p = policy();
        Self::start_with(p.clone(), p, opts).await
    }

    pub async fn start_with(
        policy: Arc<Policy>,
        model: Arc<dyn BatchStep>,
        opts: ServerOptions,
    ) -> TestServer {
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let metrics_listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let metrics_addr = metrics_listener.local_addr().unwrap();
        let (tx, rx) = oneshot::channel::<()>();
        let handle = tokio::spawn(run_server_with(
            policy,
            model,
            opts,
            listener,
            metrics_listener,
            async {
                let _ = rx.await;
            },
        ));
        TestServer {
            addr,
            metrics_addr,
            shutdown: Some(tx),
            handle: Some(handle),
        }
    }

    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    pub async fn client(&self) -> PolicyClient {
        PolicyClient::connect(self.url()).await.expect("connect")
    }

    /// Signals shutdown (like SIGTERM) without waiting.
    pub fn signal(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
    }

    /// Signals shutdown and waits for `run_server` to return.
    pub async fn stop(mut self) -> anyhow::Result<()> {
        self.signal();
        match self.handle.take() {
            Some(h) => h.await.expect("server task"),
            None => Ok(()),
        }
    }

    pub async fn join(mut self) -> anyhow::Result<()> {
        match self.handle.take() {
            Some(h) => h.await.expect("server task"),
            None => Ok(()),
        }
    }

    /// GET /metrics as text.
    pub async fn metrics(&self) -> String {
        scrape(self.metrics_addr, "/metrics").await
    }
}

pub async fn scrape(addr: std::net::SocketAddr, path: &str) -> String {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
    s.write_all(
        format!("GET {path} HTTP/1.1\r\nHost: test\r\nConnection: close\r\n\r\n").as_bytes(),
    )
    .await
    .unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).await.unwrap();
    out
}

/// The value of a metric line `name{labels} value` (labels exactly as rendered), or 0.
pub fn metric(text: &str, series: &str) -> f64 {
    text.lines()
        .find_map(|l| {
            l.strip_prefix(series)
                .and_then(|rest| rest.strip_prefix(' '))
                .and_then(|v| v.trim().parse().ok())
        })
        .unwrap_or(0.0)
}

/// Default options with a 5 s shutdown grace; tests shrink TTL, capacity and queue as needed.
pub fn opts() -> ServerOptions {
    ServerOptions {
        shutdown_grace: Duration::from_secs(5),
        ..ServerOptions::default()
    }
}

/// A deterministic observation for (seed): images and state differ for every seed.
pub fn frame(meta: &PolicyMetadata, seed: u64) -> Observation {
    let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let images: Vec<_> = meta
        .cameras
        .iter()
        .map(|c| {
            let n = (c.height * c.width * 3) as usize;
            (
                c.name.clone(),
                raw_rgb8(
                    c.height,
                    c.width,
                    (0..n).map(|_| (next() >> 24) as u8).collect(),
                ),
            )
        })
        .collect();
    let state: Vec<f32> = (0..meta.state_dim)
        .map(|_| ((next() >> 40) as f32 / (1u64 << 24) as f32) - 0.5)
        .collect();
    observation(images, &state)
}

/// An instruction inside the built-in model's closed vocabulary.
pub const INSTR: &str = "pick up the cube";

/// The i-th instruction the model was trained on (metadata's `instructions`), cycling.
pub fn instruction(i: usize) -> String {
    let p = policy();
    let all = &p.config().embodiment.instructions;
    if all.is_empty() {
        INSTR.to_string()
    } else {
        all[i % all.len()].clone()
    }
}
