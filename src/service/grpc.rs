//! `hamlet.v1.PolicyService`: each handler validates, consults the episode store, queues the step
//! on the engine, commits the advanced memory and answers. Unary `Act` and `StreamAct` share
//! [`PolicyServiceImpl::act_one`], so their answers are identical for the same episode.
//!
//! Draining: once [`PolicyServiceImpl::begin_drain`] is called, new calls (and new messages on
//! open streams) get `UNAVAILABLE`, while calls already past the door finish;
//! [`PolicyServiceImpl::wait_idle`] waits for them.

use std::future::Future;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::sync::{mpsc, watch, Notify};
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status, Streaming};

use super::conversions::remap_decode_status;
use super::validation::{self, ObservationSpec};
use super::ServiceError;
use crate::engine::Engine;
use crate::metrics::Metrics;
use crate::model::policy::{noise_seed, Policy, StepInput};
use crate::proto::v1::policy_service_server::PolicyService;
use crate::proto::v1::{
    ActRequest, ActResponse, CameraSpec, EndEpisodeRequest, EndEpisodeResponse, GetMetadataRequest,
    PolicyMetadata, StartEpisodeRequest, StartEpisodeResponse, Timing,
};
use crate::session::store::{Begin, EpisodeStore};

/// Messages buffered towards a StreamAct client; the producer waits (in order) beyond this.
const STREAM_BUFFER: usize = 4;

/// The service; cheap to clone (tonic clones it per connection).
#[derive(Clone)]
pub struct PolicyServiceImpl {
    inner: Arc<Shared>,
}

struct Shared {
    policy: Arc<Policy>,
    store: EpisodeStore,
    engine: Engine,
    metrics: Arc<Metrics>,
    spec: ObservationSpec,
    metadata: PolicyMetadata,
    draining: watch::Sender<bool>,
    in_flight: AtomicUsize,
    idle: Notify,
}

/// Counts a call as in flight until dropped, so draining can wait for it.
struct CallGuard<'a>(&'a Shared);

impl Drop for CallGuard<'_> {
    fn drop(&mut self) {
        if self.0.in_flight.fetch_sub(1, Ordering::SeqCst) == 1 {
            self.0.idle.notify_waiters();
        }
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

impl PolicyServiceImpl {
    pub fn new(
        policy: Arc<Policy>,
        store: EpisodeStore,
        engine: Engine,
        metrics: Arc<Metrics>,
    ) -> Self {
        let cfg = policy.config();
        let spec = ObservationSpec {
            cameras: cfg.embodiment.cameras.clone(),
            state_dim: cfg.embodiment.state_dim,
        };
        let metadata = PolicyMetadata {
            model_name: cfg.model_name.clone(),
            cameras: cfg
                .embodiment
                .cameras
                .iter()
                .map(|c| CameraSpec {
                    name: c.name.clone(),
                    height: c.height,
                    width: c.width,
                })
                .collect(),
            state_dim: cfg.embodiment.state_dim as u32,
            action_dim: cfg.embodiment.action_dim as u32,
            // What a call returns (and what a client executes before the next one).
            action_horizon: policy.actions_per_call() as u32,
            history_length: policy.history_length() as u32,
            moment_tokens: cfg.hamlet.moment_tokens as u32,
            memory_mode: policy.memory_mode().as_str().to_string(),
            state_names: cfg.embodiment.state_names.clone(),
            action_names: cfg.embodiment.action_names.clone(),
            instructions: cfg.embodiment.instructions.clone(),
        };
        let (draining, _) = watch::channel(false);
        PolicyServiceImpl {
            inner: Arc::new(Shared {
                policy,
                store,
                engine,
                metrics,
                spec,
                metadata,
                draining,
                in_flight: AtomicUsize::new(0),
                idle: Notify::new(),
            }),
        }
    }

    pub fn store(&self) -> &EpisodeStore {
        &self.inner.store
    }

    /// New calls get `UNAVAILABLE` from now on; calls already running finish.
    pub fn begin_drain(&self) {
        self.inner.draining.send_replace(true);
    }

    pub fn is_draining(&self) -> bool {
        *self.inner.draining.borrow()
    }

    /// Waits until no call is in flight, or `timeout`; true if idle.
    pub async fn wait_idle(&self, timeout: Duration) -> bool {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let notified = self.inner.idle.notified();
            if self.inner.in_flight.load(Ordering::SeqCst) == 0 {
                return true;
            }
            if tokio::time::timeout_at(deadline, notified).await.is_err() {
                return self.inner.in_flight.load(Ordering::SeqCst) == 0;
            }
        }
    }

    /// Admits a call: counted in flight first, then checked against draining, so a drain that
    /// saw zero calls in flight can never be followed by an admitted call.
    fn admit(&self) -> Result<CallGuard<'_>, ServiceError> {
        self.inner.in_flight.fetch_add(1, Ordering::SeqCst);
        let guard = CallGuard(&self.inner);
        if self.is_draining() {
            return Err(ServiceError::Draining);
        }
        Ok(guard)
    }

    /// Runs a unary handler body: admission, status mapping, request counting.
    async fn unary<T, F>(&self, method: &'static str, body: F) -> Result<Response<T>, Status>
    where
        F: Future<Output = Result<T, ServiceError>>,
    {
        let result = match self.admit() {
            Ok(_guard) => body.await,
            Err(e) => Err(e),
        };
        self.finish(method, result).map(Response::new)
    }

    fn fail(&self, method: &'static str, e: ServiceError) -> Status {
        let status = Status::from(e);
        self.inner.metrics.count_request(method, status.code());
        status
    }

    fn finish<T>(
        &self,
        method: &'static str,
        result: Result<T, ServiceError>,
    ) -> Result<T, Status> {
        let result = result.map_err(|e| {
            let status = Status::from(e);
            tracing::debug!(method, code = ?status.code(), message = status.message(), "call failed");
            status
        });
        let code = match &result {
            Ok(_) => tonic::Code::Ok,
            Err(s) => s.code(),
        };
        self.inner.metrics.count_request(method, code);
        result
    }

    fn start_episode_inner(
        &self,
        req: StartEpisodeRequest,
    ) -> Result<StartEpisodeResponse, ServiceError> {
        let instruction = validation::validate_instruction(&req.instruction)?;
        let episode_id = if req.episode_id.is_empty() {
            uuid::Uuid::new_v4().to_string()
        } else {
            validation::validate_episode_id(&req.episode_id)?;
            req.episode_id
        };
        let tokens = self
            .inner
            .policy
            .tokenize(instruction)
            .map_err(|e| ServiceError::Tokenizer(e.to_string()))?;
        self.inner
            .store
            .start(&episode_id, tokens, self.inner.policy.new_memory())?;
        tracing::debug!(episode_id = %episode_id, "episode started");
        Ok(StartEpisodeResponse {
            episode_id,
            history_length: self.inner.policy.history_length() as u32,
        })
    }

    /// One step of one episode: the semantics of both `Act` and each `StreamAct` message.
    pub async fn act_one(&self, req: ActRequest) -> Result<ActResponse, ServiceError> {
        let started = Instant::now();
        validation::validate_episode_id(&req.episode_id)?;
        let decoded = self.inner.spec.decode(req.observation.as_ref())?;
        let decode_time = started.elapsed();
        let mut ticket = loop {
            match self
                .inner
                .store
                .begin_step(&req.episode_id, req.step, decoded.digest)?
            {
                Begin::Replay(response) => return Ok(response),
                // Returns once the other call for this episode finished, committed or not.
                Begin::Wait(mut done) => {
                    let _ = done.changed().await;
                }
                Begin::Compute(ticket) => break ticket,
            }
        };
        let memory = ticket
            .take_memory()
            .ok_or_else(|| ServiceError::Internal("step ticket without memory".into()))?;
        let input = StepInput {
            images: decoded.images,
            state: decoded.state,
            tokens: ticket.tokens().to_vec(),
            noise_seed: noise_seed(&req.episode_id, req.step),
        };
        let stepped = self.inner.engine.submit(input, memory).await?;
        let cfg = self.inner.policy.config();
        let (horizon, dim) = (
            self.inner.policy.actions_per_call(),
            cfg.embodiment.action_dim,
        );
        if stepped.output.actions.len() != horizon * dim {
            return Err(ServiceError::Internal(format!(
                "the policy returned {} action values; expected {horizon} x {dim}",
                stepped.output.actions.len()
            )));
        }
        let t = &stepped.output.timing;
        let total = started.elapsed();
        let m = &self.inner.metrics;
        m.observe_stage("queue", stepped.queue_time);
        m.observe_stage("decode", decode_time);
        m.observe_stage("backbone", t.backbone);
        m.observe_stage("memory", t.memory);
        m.observe_stage("action_head", t.action_head);
        m.observe_stage("total", total);
        let response = ActResponse {
            episode_id: req.episode_id,
            step: req.step,
            actions: Some(validation::actions_tensor(
                &stepped.output.actions,
                horizon,
                dim,
            )),
            // The current frame always counts (single_frame mode never pushes to its window).
            history_filled: stepped
                .memory
                .filled()
                .clamp(1, self.inner.policy.history_length().max(1))
                as u32,
            timing: Some(Timing {
                queue_ms: ms(stepped.queue_time),
                decode_ms: ms(decode_time),
                backbone_ms: ms(t.backbone),
                memory_ms: ms(t.memory),
                action_head_ms: ms(t.action_head),
                total_ms: ms(total),
            }),
            replayed: false,
        };
        ticket.commit(stepped.memory, response.clone())?;
        Ok(response)
    }
}

#[tonic::async_trait]
impl PolicyService for PolicyServiceImpl {
    async fn get_metadata(
        &self,
        _req: Request<GetMetadataRequest>,
    ) -> Result<Response<PolicyMetadata>, Status> {
        self.unary("GetMetadata", async { Ok(self.inner.metadata.clone()) })
            .await
    }

    async fn start_episode(
        &self,
        req: Request<StartEpisodeRequest>,
    ) -> Result<Response<StartEpisodeResponse>, Status> {
        let req = req.into_inner();
        self.unary("StartEpisode", async { self.start_episode_inner(req) })
            .await
    }

    async fn act(&self, req: Request<ActRequest>) -> Result<Response<ActResponse>, Status> {
        let req = req.into_inner();
        self.unary("Act", self.act_one(req)).await
    }

    async fn end_episode(
        &self,
        req: Request<EndEpisodeRequest>,
    ) -> Result<Response<EndEpisodeResponse>, Status> {
        let req = req.into_inner();
        self.unary("EndEpisode", async {
            validation::validate_episode_id(&req.episode_id)?;
            let steps = self.inner.store.end(&req.episode_id)?;
            Ok(EndEpisodeResponse { steps })
        })
        .await
    }

    type StreamActStream = ReceiverStream<Result<ActResponse, Status>>;

    /// Answers in order; the first error ends the stream with its status (the episode stays as
    /// it was, so a client can open a new stream and carry on). A client that goes away ends the
    /// producer: its send fails, or the wait for its next message does.
    async fn stream_act(
        &self,
        req: Request<Streaming<ActRequest>>,
    ) -> Result<Response<Self::StreamActStream>, Status> {
        if let Err(e) = self.admit() {
            return Err(self.fail("StreamAct", e));
        }
        let mut inbound = req.into_inner();
        let (tx, rx) = mpsc::channel(STREAM_BUFFER);
        let svc = self.clone();
        let mut draining = self.inner.draining.subscribe();
        tokio::spawn(async move {
            loop {
                let next = tokio::select! {
                    biased;
                    _ = tx.closed() => break,
                    _ = async { let _ = draining.wait_for(|d| *d).await; } => {
                        let _ = tx.send(Err(svc.fail("StreamAct", ServiceError::Draining))).await;
                        break;
                    }
                    next = inbound.message() => next,
                };
                let req = match next {
                    Ok(Some(req)) => req,
                    Ok(None) => break,
                    Err(status) => {
                        let status = remap_decode_status(status);
                        svc.inner.metrics.count_request("StreamAct", status.code());
                        let _ = tx.send(Err(status)).await;
                        break;
                    }
                };
                let result = match svc.admit() {
                    Ok(_guard) => tokio::select! {
                        r = svc.act_one(req) => r,
                        // Cancelling drops the step ticket: the episode is left as it was.
                        _ = tx.closed() => break,
                    },
                    Err(e) => Err(e),
                };
                let result = svc.finish("StreamAct", result);
                let failed = result.is_err();
                if tx.send(result).await.is_err() || failed {
                    break;
                }
            }
        });
        Ok(Response::new(ReceiverStream::new(rx)))
    }
}
