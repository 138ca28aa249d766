//! Prometheus metrics of the server (DESIGN §3), one registry per server instance, every metric
//! described at start-up, served as text on a separate HTTP port at `/metrics`.
//!
//! The act-duration stages and the peak memory are the quantities of the paper's efficiency
//! table, measured per served step; [`alloc`] provides the counting allocator behind the peak.

pub mod alloc;

use std::convert::Infallible;
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use http_body_util::Full;
use hyper::body::{Bytes, Incoming};
use hyper::server::conn::http1;
use hyper::service::service_fn;
use hyper::{Request, Response, StatusCode};
use hyper_util::rt::TokioIo;
use prometheus::{
    exponential_buckets, Encoder, Histogram, HistogramOpts, HistogramVec, IntCounterVec, IntGauge,
    IntGaugeVec, Opts, Registry, TextEncoder,
};
use tokio::net::TcpListener;

/// Stages of `hamlet_act_duration_seconds`, in the order of a request's life.
pub const STAGES: [&str; 6] = [
    "queue",
    "decode",
    "backbone",
    "memory",
    "action_head",
    "total",
];

/// The RPCs of `hamlet.v1.PolicyService` (the `method` label of `hamlet_requests_total`).
pub const METHODS: [&str; 5] = [
    "GetMetadata",
    "StartEpisode",
    "Act",
    "EndEpisode",
    "StreamAct",
];

/// Why an episode left the store (`hamlet_episodes_ended_total{reason}`).
pub const END_REASONS: [&str; 3] = ["ended", "expired", "evicted"];

/// What `hamlet_model_info` reports, copied from the policy at start-up.
#[derive(Debug, Clone)]
pub struct ModelInfo {
    pub model_name: String,
    pub memory_mode: String,
    pub history_length: usize,
    pub moment_tokens: usize,
    pub action_horizon: usize,
    pub action_dim: usize,
    pub state_dim: usize,
    pub cameras: usize,
    pub parameter_bytes: usize,
}

/// Every metric of the server, registered in its own [`Registry`] so that several servers (as in
/// the integration tests) can live in one process.
#[derive(Clone)]
pub struct Metrics {
    registry: Registry,
    pub act_duration: HistogramVec,
    pub peak_memory: Histogram,
    pub requests: IntCounterVec,
    pub episodes_active: IntGauge,
    pub episodes_ended: IntCounterVec,
    pub episode_memory_bytes: IntGauge,
    pub batch_size: Histogram,
    pub model_info: IntGaugeVec,
}

impl Metrics {
    pub fn new(info: &ModelInfo) -> Result<Self, prometheus::Error> {
        let registry = Registry::new();
        // 100 µs .. ~52 s: a tiny CPU model steps in milliseconds, a full-size one in seconds.
        let act_duration = HistogramVec::new(
            HistogramOpts::new(
                "hamlet_act_duration_seconds",
                "Time of one Act step by stage: queue wait, request decoding, backbone, memory module, action head, and total server time",
            )
            .buckets(exponential_buckets(1e-4, 2.0, 20)?),
            &["stage"],
        )?;
        // 4 KiB .. 16 GiB.
        let peak_memory = Histogram::with_opts(
            HistogramOpts::new(
                "hamlet_act_peak_memory_bytes",
                "Peak bytes allocated during a policy step above the level before it (parameters excluded)",
            )
            .buckets(exponential_buckets(4096.0, 2.0, 23)?),
        )?;
        let requests = IntCounterVec::new(
            Opts::new(
                "hamlet_requests_total",
                "gRPC requests answered, by method and status code (StreamAct counts each message)",
            ),
            &["method", "code"],
        )?;
        let episodes_active = IntGauge::new(
            "hamlet_episodes_active",
            "Episodes currently held in the session store",
        )?;
        let episodes_ended = IntCounterVec::new(
            Opts::new("hamlet_episodes_ended_total", "Episodes removed from the store, by reason: ended by the client, expired after the idle TTL, evicted at capacity"),
            &["reason"],
        )?;
        let episode_memory_bytes = IntGauge::new(
            "hamlet_episode_memory_bytes",
            "Bytes held by all live episodes' history windows",
        )?;
        let batch_size = Histogram::with_opts(
            HistogramOpts::new(
                "hamlet_batch_size",
                "Episodes stepped together in one policy call",
            )
            .buckets(vec![1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0]),
        )?;
        let model_info = IntGaugeVec::new(
            Opts::new(
                "hamlet_model_info",
                "The served model; the value is always 1",
            ),
            &[
                "model_name",
                "memory_mode",
                "history_length",
                "moment_tokens",
                "action_horizon",
                "action_dim",
                "state_dim",
                "cameras",
                "parameter_bytes",
            ],
        )?;
        registry.register(Box::new(act_duration.clone()))?;
        registry.register(Box::new(peak_memory.clone()))?;
        registry.register(Box::new(requests.clone()))?;
        registry.register(Box::new(episodes_active.clone()))?;
        registry.register(Box::new(episodes_ended.clone()))?;
        registry.register(Box::new(episode_memory_bytes.clone()))?;
        registry.register(Box::new(batch_size.clone()))?;
        registry.register(Box::new(model_info.clone()))?;

        model_info
            .with_label_values(&[
                info.model_name.as_str(),
                info.memory_mode.as_str(),
                &info.history_length.to_string(),
                &info.moment_tokens.to_string(),
                &info.action_horizon.to_string(),
                &info.action_dim.to_string(),
                &info.state_dim.to_string(),
                &info.cameras.to_string(),
                &info.parameter_bytes.to_string(),
            ])
            .set(1);
        // Touch every labelled series so dashboards see zeros instead of gaps from the start.
        for stage in STAGES {
            act_duration.with_label_values(&[stage]);
        }
        for reason in END_REASONS {
            episodes_ended.with_label_values(&[reason]);
        }
        for method in METHODS {
            requests.with_label_values(&[method, "OK"]);
        }
        Ok(Metrics {
            registry,
            act_duration,
            peak_memory,
            requests,
            episodes_active,
            episodes_ended,
            episode_memory_bytes,
            batch_size,
            model_info,
        })
    }

    pub fn observe_stage(&self, stage: &str, d: Duration) {
        self.act_duration
            .with_label_values(&[stage])
            .observe(d.as_secs_f64());
    }

    pub fn count_request(&self, method: &str, code: tonic::Code) {
        self.requests
            .with_label_values(&[method, code_name(code)])
            .inc();
    }

    pub fn count_ended(&self, reason: &str) {
        self.episodes_ended.with_label_values(&[reason]).inc();
    }

    /// The registry in Prometheus text exposition format.
    pub fn render(&self) -> String {
        let mut buf = Vec::new();
        // Encoding into a Vec only fails on metric families with invalid names, which the
        // constructors above already rejected.
        if let Err(e) = TextEncoder::new().encode(&self.registry.gather(), &mut buf) {
            tracing::warn!(error = %e, "encoding metrics failed");
        }
        String::from_utf8_lossy(&buf).into_owned()
    }
}

/// The gRPC code as the canonical upper-case name (`OK`, `INVALID_ARGUMENT`, …).
pub fn code_name(code: tonic::Code) -> &'static str {
    use tonic::Code::*;
    match code {
        Ok => "OK",
        Cancelled => "CANCELLED",
        Unknown => "UNKNOWN",
        InvalidArgument => "INVALID_ARGUMENT",
        DeadlineExceeded => "DEADLINE_EXCEEDED",
        NotFound => "NOT_FOUND",
        AlreadyExists => "ALREADY_EXISTS",
        PermissionDenied => "PERMISSION_DENIED",
        ResourceExhausted => "RESOURCE_EXHAUSTED",
        FailedPrecondition => "FAILED_PRECONDITION",
        Aborted => "ABORTED",
        OutOfRange => "OUT_OF_RANGE",
        Unimplemented => "UNIMPLEMENTED",
        Internal => "INTERNAL",
        Unavailable => "UNAVAILABLE",
        DataLoss => "DATA_LOSS",
        Unauthenticated => "UNAUTHENTICATED",
    }
}

/// Serves `GET /metrics` (anything else is 404) until `shutdown` resolves. Connections are
/// HTTP/1.1; a scrape in progress when `shutdown` fires is dropped with the task.
pub async fn serve_metrics(
    listener: TcpListener,
    metrics: Arc<Metrics>,
    shutdown: impl Future<Output = ()>,
) -> std::io::Result<()> {
    tokio::pin!(shutdown);
    let mut connections = tokio::task::JoinSet::new();
    loop {
        let (stream, _peer) = tokio::select! {
            _ = &mut shutdown => break,
            accepted = listener.accept() => match accepted {
                Ok(s) => s,
                Err(e) => {
                    // Accept errors (e.g. too many open files) are transient; keep serving.
                    tracing::warn!(error = %e, "metrics listener accept failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
        };
        let metrics = metrics.clone();
        connections.spawn(async move {
            let service = service_fn(move |req: Request<Incoming>| {
                let metrics = metrics.clone();
                async move { Ok::<_, Infallible>(metrics_response(&req, &metrics)) }
            });
            if let Err(e) = http1::Builder::new()
                .serve_connection(TokioIo::new(stream), service)
                .await
            {
                tracing::debug!(error = %e, "metrics connection ended with an error");
            }
        });
        // Reap finished connection tasks so the set does not grow with every scrape.
        while connections.try_join_next().is_some() {}
    }
    connections.abort_all();
    Ok(())
}

fn metrics_response<B>(req: &Request<B>, metrics: &Metrics) -> Response<Full<Bytes>> {
    let mut resp = if req.uri().path() == "/metrics" {
        let mut r = Response::new(Full::new(Bytes::from(metrics.render())));
        r.headers_mut().insert(
            hyper::header::CONTENT_TYPE,
            hyper::header::HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
        );
        r
    } else {
        let mut r = Response::new(Full::new(Bytes::from_static(
            b"not found; metrics are at /metrics\n",
        )));
        *r.status_mut() = StatusCode::NOT_FOUND;
        r
    };
    resp.headers_mut().insert(
        hyper::header::CACHE_CONTROL,
        hyper::header::HeaderValue::from_static("no-store"),
    );
    resp
}

#[cfg(test)]
pub(crate) fn test_info() -> ModelInfo {
    ModelInfo {
        model_name: "test-model".into(),
        memory_mode: "hamlet".into(),
        history_length: 4,
        moment_tokens: 4,
        action_horizon: 16,
        action_dim: 4,
        state_dim: 4,
        cameras: 2,
        parameter_bytes: 1000,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_metric_is_described_from_the_start() {
        let m = Metrics::new(&test_info()).unwrap();
        let text = m.render();
        for name in [
            "hamlet_act_duration_seconds",
            "hamlet_act_peak_memory_bytes",
            "hamlet_episodes_active",
            "hamlet_episodes_ended_total",
            "hamlet_episode_memory_bytes",
            "hamlet_batch_size",
            "hamlet_model_info",
        ] {
            assert!(
                text.contains(&format!("# HELP {name} ")),
                "{name} missing:\n{text}"
            );
        }
        assert!(text.contains("stage=\"action_head\""));
        assert!(text.contains("model_name=\"test-model\""));
        m.count_request("Act", tonic::Code::InvalidArgument);
        assert!(m
            .render()
            .contains("hamlet_requests_total{code=\"INVALID_ARGUMENT\",method=\"Act\"} 1"));
    }

    #[tokio::test]
    async fn http_endpoint_serves_text_and_404() {
        use tokio::io::{AsyncReadExt, AsyncWriteExt};
        let m = Arc::new(Metrics::new(&test_info()).unwrap());
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let task = tokio::spawn(serve_metrics(listener, m, async {
            let _ = rx.await;
        }));
        for (path, want) in [("/metrics", "200 OK"), ("/other", "404 Not Found")] {
            let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
            s.write_all(
                format!("GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").as_bytes(),
            )
            .await
            .unwrap();
            let mut out = String::new();
            s.read_to_string(&mut out).await.unwrap();
            assert!(out.contains(want), "{path}: {out}");
            if path == "/metrics" {
                assert!(out.contains("hamlet_model_info"));
            }
        }
        tx.send(()).unwrap();
        task.await.unwrap().unwrap();
    }
}
