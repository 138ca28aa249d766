//! The serving process: flags ([`ServeArgs`]), listeners, the gRPC server (PolicyService, health,
//! reflection), the metrics endpoint, the TTL sweeper, and graceful shutdown.
//!
//! Shutdown (SIGTERM or SIGINT, or the future given to [`run_server`]): health turns
//! NOT_SERVING for "" and "hamlet.v1.PolicyService", new calls get `UNAVAILABLE`, calls in
//! flight finish; after at most `--shutdown-grace` (default 10 s) the server stops anyway and
//! [`serve`] returns `Ok`, so the process exits 0 within the grace period plus a moment.

use std::future::Future;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio_stream::wrappers::TcpListenerStream;
use tokio_stream::StreamExt;
use tonic::transport::Server;
use tonic_health::ServingStatus;

use super::conversions::OversizeAsResourceExhausted;
use super::grpc::PolicyServiceImpl;
use crate::engine::{BatchStep, Engine, EngineConfig};
use crate::metrics::{alloc, serve_metrics, Metrics, ModelInfo};
use crate::model::config::MemoryMode;
use crate::model::policy::Policy;
use crate::proto::v1::policy_service_server::PolicyServiceServer;
use crate::session::store::{EpisodeStore, StoreConfig};

/// Parses a duration: a number of seconds (`300`, `0.5`) or a number with a unit `ms`, `s`,
/// `m` or `h` (`250ms`, `300s`, `5m`, `1h`).
pub fn parse_duration(s: &str) -> Result<Duration, String> {
    let s = s.trim();
    let split = s
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(s.len());
    let (num, unit) = s.split_at(split);
    let value: f64 = num.parse().map_err(|_| {
        format!(
            "invalid duration {s:?}: expected seconds or a number with ms, s, m or h, e.g. 300s"
        )
    })?;
    let scale = match unit.trim() {
        "" | "s" => 1.0,
        "ms" => 1e-3,
        "m" => 60.0,
        "h" => 3600.0,
        other => {
            return Err(format!(
                "invalid duration unit {other:?} in {s:?}: expected ms, s, m or h"
            ))
        }
    };
    Duration::try_from_secs_f64(value * scale).map_err(|e| format!("invalid duration {s:?}: {e}"))
}

/// `hamlet serve`: every flag has a default, so no flags at all serves the built-in model.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// gRPC address.
    #[arg(long, env = "HAMLET_LISTEN", default_value = "0.0.0.0:50051")]
    pub listen: SocketAddr,
    /// Prometheus metrics address (served at /metrics).
    #[arg(long, env = "HAMLET_METRICS_LISTEN", default_value = "0.0.0.0:9464")]
    pub metrics_listen: SocketAddr,
    /// Checkpoint directory (config.json, model.safetensors, tokenizer.json, stats.json);
    /// default: the model built into the binary.
    #[arg(long, env = "HAMLET_CHECKPOINT", value_name = "DIR")]
    pub checkpoint: Option<PathBuf>,
    /// Override the checkpoint's memory mode: hamlet, single_frame or multi_frame.
    #[arg(long, env = "HAMLET_MEMORY_MODE")]
    pub memory_mode: Option<MemoryMode>,
    /// Live episodes at most; at capacity the least-recently-used idle episode is evicted.
    #[arg(long, env = "HAMLET_MAX_EPISODES", default_value_t = 1024)]
    pub max_episodes: usize,
    /// Idle time after which an episode expires: seconds, or a number with ms/s/m/h
    /// (e.g. 300, 300s, 5m); 0 never expires.
    #[arg(long, env = "HAMLET_EPISODE_TTL", default_value = "300s", value_parser = parse_duration)]
    pub episode_ttl: Duration,
    /// Steps waiting for a compute thread at most; beyond it calls get RESOURCE_EXHAUSTED.
    #[arg(long, env = "HAMLET_QUEUE_DEPTH", default_value_t = 64)]
    pub queue_depth: usize,
    /// Largest accepted request message in bytes (larger: RESOURCE_EXHAUSTED).
    #[arg(long, env = "HAMLET_MAX_MESSAGE_BYTES", default_value_t = 4 * 1024 * 1024)]
    pub max_message_bytes: usize,
    /// Compute threads running policy steps (each steps whole batches).
    #[arg(long, env = "HAMLET_THREADS", default_value_t = 1)]
    pub threads: usize,
    /// Episodes stepped together in one policy call at most (only requests already waiting are
    /// batched; a lone request is never delayed).
    #[arg(long, env = "HAMLET_MAX_BATCH", default_value_t = 8)]
    pub max_batch: usize,
    /// How long shutdown waits for calls in flight before stopping anyway (same syntax as
    /// --episode-ttl).
    #[arg(long, env = "HAMLET_SHUTDOWN_GRACE", default_value = "10s", value_parser = parse_duration)]
    pub shutdown_grace: Duration,
    /// Standard deviation of the flow-matching start noise: 1 samples the action distribution
    /// the model learned; smaller values sample nearer its centre (0: deterministic chunks).
    /// Default: the checkpoint's `action_head.inference_noise_scale` (1 if it has none).
    #[arg(long, env = "HAMLET_NOISE_SCALE")]
    pub noise_scale: Option<f32>,
    /// Actions returned per call: the first K of each chunk, K a divisor of the chunk length.
    /// The history then reads every (chunk length / K)-th call, so a client that executes each
    /// answer whole keeps the memory at the trained spacing while the policy re-plans every K
    /// steps. Default: the checkpoint's `action_head.actions_per_call` (the whole chunk if it
    /// has none).
    #[arg(long, env = "HAMLET_ACTIONS_PER_CALL")]
    pub actions_per_call: Option<usize>,
}

/// What [`run_server`] needs besides the model and the listeners.
#[derive(Debug, Clone)]
pub struct ServerOptions {
    pub store: StoreConfig,
    pub engine: EngineConfig,
    pub max_message_bytes: usize,
    pub shutdown_grace: Duration,
}

impl Default for ServerOptions {
    fn default() -> Self {
        ServerOptions {
            store: StoreConfig::default(),
            engine: EngineConfig::default(),
            max_message_bytes: 4 * 1024 * 1024,
            shutdown_grace: Duration::from_secs(10),
        }
    }
}

impl ServeArgs {
    pub fn options(&self) -> ServerOptions {
        ServerOptions {
            store: StoreConfig {
                max_episodes: self.max_episodes.max(1),
                ttl: self.episode_ttl,
                ..StoreConfig::default()
            },
            engine: EngineConfig {
                queue_depth: self.queue_depth.max(1),
                max_batch: self.max_batch.max(1),
                threads: self.threads.max(1),
            },
            max_message_bytes: self.max_message_bytes,
            shutdown_grace: self.shutdown_grace,
        }
    }
}

/// Loads the policy, binds both addresses and serves until SIGTERM/SIGINT.
pub async fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let (checkpoint, mode) = (args.checkpoint.clone(), args.memory_mode);
    let mut policy = tokio::task::spawn_blocking(move || match &checkpoint {
        Some(dir) => Policy::load(dir, mode)
            .map_err(|e| anyhow::anyhow!("loading checkpoint {}: {e}", dir.display())),
        None => {
            Policy::builtin(mode).map_err(|e| anyhow::anyhow!("loading the built-in model: {e}"))
        }
    })
    .await
    .context("model loading thread")??;
    if let Some(scale) = args.noise_scale {
        policy
            .set_noise_scale(scale)
            .map_err(|e| anyhow::anyhow!("--noise-scale: {e}"))?;
    }
    if let Some(k) = args.actions_per_call {
        policy
            .set_actions_per_call(k)
            .map_err(|e| anyhow::anyhow!("--actions-per-call: {e}"))?;
    }
    let listener = TcpListener::bind(args.listen)
        .await
        .with_context(|| format!("binding --listen {}", args.listen))?;
    let metrics_listener = TcpListener::bind(args.metrics_listen)
        .await
        .with_context(|| format!("binding --metrics-listen {}", args.metrics_listen))?;
    tracing::info!(
        grpc = %args.listen,
        metrics = %args.metrics_listen,
        model = %policy.config().model_name,
        memory_mode = %policy.memory_mode(),
        history_length = policy.history_length(),
        noise_scale = policy.noise_scale(),
        actions_per_call = policy.actions_per_call(),
        "serving"
    );
    run_server(
        Arc::new(policy),
        args.options(),
        listener,
        metrics_listener,
        shutdown_signal(),
    )
    .await
}

/// Resolves on SIGTERM or SIGINT (Ctrl-C).
pub async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = term.recv() => tracing::info!("SIGTERM received"),
                    _ = tokio::signal::ctrl_c() => tracing::info!("SIGINT received"),
                }
            }
            Err(e) => {
                tracing::warn!(error = %e, "cannot listen for SIGTERM; only SIGINT stops the server");
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

async fn until_true(mut rx: watch::Receiver<bool>) {
    let _ = rx.wait_for(|v| *v).await;
}

/// Serves `policy` on already-bound listeners until `shutdown` resolves, then drains (see the
/// module docs). Tests bind `127.0.0.1:0` and pass the listeners in.
pub async fn run_server(
    policy: Arc<Policy>,
    opts: ServerOptions,
    listener: TcpListener,
    metrics_listener: TcpListener,
    shutdown: impl Future<Output = ()> + Send,
) -> anyhow::Result<()> {
    let model: Arc<dyn BatchStep> = policy.clone();
    run_server_with(policy, model, opts, listener, metrics_listener, shutdown).await
}

/// [`run_server`] with the stepping done by `model` instead of `policy` itself (metadata,
/// tokenizer and memories still come from `policy`): tests wrap the policy to add latency or
/// failures, benchmarks to instrument it.
pub async fn run_server_with(
    policy: Arc<Policy>,
    model: Arc<dyn BatchStep>,
    opts: ServerOptions,
    listener: TcpListener,
    metrics_listener: TcpListener,
    shutdown: impl Future<Output = ()> + Send,
) -> anyhow::Result<()> {
    let cfg = policy.config();
    let info = ModelInfo {
        model_name: cfg.model_name.clone(),
        memory_mode: policy.memory_mode().as_str().to_string(),
        history_length: policy.history_length(),
        moment_tokens: cfg.hamlet.moment_tokens,
        action_horizon: policy.actions_per_call(),
        action_dim: cfg.embodiment.action_dim,
        state_dim: cfg.embodiment.state_dim,
        cameras: cfg.embodiment.cameras.len(),
        parameter_bytes: policy.parameter_bytes(),
    };
    let metrics = Arc::new(Metrics::new(&info).context("registering metrics")?);
    if !alloc::is_installed() {
        tracing::warn!(
            "the counting allocator is not installed; hamlet_act_peak_memory_bytes stays empty \
             (declare hamlet::metrics::alloc::CountingAllocator as #[global_allocator])"
        );
    }
    let store = EpisodeStore::new(opts.store.clone(), metrics.clone());
    let engine = Engine::start(model, opts.engine.clone(), metrics.clone())
        .context("starting compute threads")?;
    let service = PolicyServiceImpl::new(policy, store.clone(), engine, metrics.clone());

    let (health, health_service) = tonic_health::server::health_reporter();
    health.set_service_status("", ServingStatus::Serving).await;
    health
        .set_serving::<PolicyServiceServer<PolicyServiceImpl>>()
        .await;
    let reflection = || {
        tonic_reflection::server::Builder::configure()
            .register_encoded_file_descriptor_set(crate::proto::FILE_DESCRIPTOR_SET)
            .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
    };
    let reflection_v1 = reflection().build_v1().context("building reflection v1")?;
    let reflection_v1alpha = reflection()
        .build_v1alpha()
        .context("building reflection v1alpha")?;
    let policy_service = PolicyServiceServer::new(service.clone())
        .max_decoding_message_size(opts.max_message_bytes)
        .max_encoding_message_size(usize::MAX);

    let (stop_tx, stop_rx) = watch::channel(false);
    let sweeper = tokio::spawn(store.clone().run_sweeper(stop_rx.clone()));
    let metrics_task = tokio::spawn(serve_metrics(
        metrics_listener,
        metrics.clone(),
        until_true(stop_rx.clone()),
    ));

    // Small request/response pairs: Nagle's algorithm would add tens of milliseconds.
    let incoming = TcpListenerStream::new(listener).map(|conn| {
        conn.inspect(|s| {
            let _ = s.set_nodelay(true);
        })
    });
    let server = Server::builder()
        .add_service(health_service)
        .add_service(reflection_v1)
        .add_service(reflection_v1alpha)
        .add_service(OversizeAsResourceExhausted::new(
            policy_service,
            metrics.clone(),
        ))
        .serve_with_incoming_shutdown(incoming, until_true(stop_rx));
    tokio::pin!(server);
    tokio::pin!(shutdown);

    let early = tokio::select! {
        r = &mut server => Some(r),
        _ = &mut shutdown => None,
    };
    if let Some(r) = early {
        let _ = stop_tx.send(true);
        r.context("gRPC server failed")?;
        return Ok(());
    }

    tracing::info!(grace = ?opts.shutdown_grace, "draining: health NOT_SERVING, new calls UNAVAILABLE");
    let deadline = tokio::time::Instant::now() + opts.shutdown_grace;
    health
        .set_service_status("", ServingStatus::NotServing)
        .await;
    health
        .set_not_serving::<PolicyServiceServer<PolicyServiceImpl>>()
        .await;
    service.begin_drain();
    if !service.wait_idle(opts.shutdown_grace).await {
        tracing::warn!("calls still in flight at the end of the shutdown grace period");
    }
    let _ = stop_tx.send(true);
    match tokio::time::timeout_at(deadline + Duration::from_millis(500), &mut server).await {
        Ok(r) => r.context("gRPC server failed while shutting down")?,
        Err(_) => tracing::warn!("connections still open after the grace period; closing them"),
    }
    let _ = sweeper.await;
    let _ = metrics_task.await;
    tracing::info!(episodes = store.len(), "server stopped");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        serve: ServeArgs,
    }

    #[test]
    fn durations() {
        assert_eq!(parse_duration("300").unwrap(), Duration::from_secs(300));
        assert_eq!(parse_duration("300s").unwrap(), Duration::from_secs(300));
        assert_eq!(parse_duration("250ms").unwrap(), Duration::from_millis(250));
        assert_eq!(parse_duration("5m").unwrap(), Duration::from_secs(300));
        assert_eq!(parse_duration("1.5h").unwrap(), Duration::from_secs(5400));
        assert_eq!(parse_duration("0").unwrap(), Duration::ZERO);
        assert!(parse_duration("5 days")
            .unwrap_err()
            .contains("expected ms, s, m or h"));
        assert!(parse_duration("abc").is_err());
        assert!(parse_duration("-1s").is_err());
    }

    #[test]
    fn no_flags_give_working_defaults() {
        let cli = Cli::try_parse_from(["hamlet"]).unwrap();
        let a = cli.serve;
        assert_eq!(a.listen.to_string(), "0.0.0.0:50051");
        assert_eq!(a.metrics_listen.to_string(), "0.0.0.0:9464");
        assert!(a.checkpoint.is_none() && a.memory_mode.is_none());
        assert_eq!(a.episode_ttl, Duration::from_secs(300));
        assert_eq!(a.noise_scale, None); // the checkpoint's
        let o = a.options();
        assert_eq!(o.store.max_episodes, 1024);
        assert_eq!(o.engine.queue_depth, 64);
        let cli = Cli::try_parse_from([
            "hamlet",
            "--memory-mode",
            "single_frame",
            "--episode-ttl",
            "2m",
        ])
        .unwrap();
        assert_eq!(cli.serve.memory_mode, Some(MemoryMode::SingleFrame));
        assert_eq!(cli.serve.episode_ttl, Duration::from_secs(120));
        assert!(Cli::try_parse_from(["hamlet", "--memory-mode", "bogus"]).is_err());
    }

    /// What `hamlet serve` with these flags (on free local ports) fails with.
    async fn serve_error(flags: &[&str]) -> String {
        let ports = ["--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0"];
        let argv = std::iter::once("hamlet")
            .chain(flags.iter().copied())
            .chain(ports);
        let cli = Cli::try_parse_from(argv).unwrap();
        serve(cli.serve).await.unwrap_err().to_string()
    }

    #[tokio::test]
    async fn a_bad_noise_scale_is_refused_before_serving() {
        let err = serve_error(&["--noise-scale=-0.5"]).await;
        assert!(
            err.contains("--noise-scale") && err.contains("-0.5"),
            "{err}"
        );
    }

    #[tokio::test]
    async fn an_actions_per_call_that_does_not_divide_the_chunk_is_refused_before_serving() {
        let err = serve_error(&["--actions-per-call", "5"]).await;
        assert!(
            err.contains("--actions-per-call") && err.contains("divide") && err.contains("got 5"),
            "{err}"
        );
    }
}
