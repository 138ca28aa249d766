//! A Rust client for robot controllers (and the integration tests): connect, read the metadata,
//! start an [`Episode`] and step it. The episode handle numbers the steps itself and retries a
//! step on `UNAVAILABLE` with the same step number and observation, which the server's
//! exactly-once semantics turn into a replay if the first attempt had in fact been answered.
//!
//! ```no_run
//! # async fn demo() -> Result<(), Box<dyn std::error::Error>> {
//! use hamlet::client::{observation, raw_rgb8, PolicyClient};
//! let mut client = PolicyClient::connect("http://127.0.0.1:50051").await?;
//! let meta = client.metadata().await?;
//! let mut episode = client.start_episode("pick up the red cube").await?;
//! let images: Vec<_> = meta.cameras.iter()
//!     .map(|c| (c.name.clone(), raw_rgb8(c.height, c.width, vec![0; (c.height * c.width * 3) as usize])))
//!     .collect();
//! let answer = episode.act(observation(images, &vec![0.0; meta.state_dim as usize])).await?;
//! let chunk = hamlet::client::actions(&answer).expect("float32 actions"); // [horizon * action_dim]
//! episode.end().await?;
//! # Ok(()) }
//! ```

use std::time::Duration;

use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::transport::{Channel, Endpoint};
use tonic::{Code, Status, Streaming};

use crate::proto::v1::policy_service_client::PolicyServiceClient;
use crate::proto::v1::{
    ActRequest, ActResponse, DType, EndEpisodeRequest, GetMetadataRequest, Image, ImageEncoding,
    Observation, PolicyMetadata, StartEpisodeRequest, Tensor,
};

/// How a step is retried on `UNAVAILABLE`.
#[derive(Debug, Clone)]
pub struct RetryPolicy {
    /// Attempts in all, the first included.
    pub attempts: u32,
    pub first_backoff: Duration,
    pub max_backoff: Duration,
}

impl Default for RetryPolicy {
    fn default() -> Self {
        RetryPolicy {
            attempts: 5,
            first_backoff: Duration::from_millis(50),
            max_backoff: Duration::from_secs(1),
        }
    }
}

/// A connection to a HAMLET policy server; cheap to clone (the channel is shared).
#[derive(Debug, Clone)]
pub struct PolicyClient {
    inner: PolicyServiceClient<Channel>,
    retry: RetryPolicy,
}

impl PolicyClient {
    /// Connects to `endpoint` (e.g. `http://127.0.0.1:50051`).
    pub async fn connect(endpoint: impl Into<String>) -> Result<Self, tonic::transport::Error> {
        let channel = Endpoint::from_shared(endpoint.into())?
            .tcp_nodelay(true)
            .connect()
            .await?;
        Ok(Self::from_channel(channel))
    }

    pub fn from_channel(channel: Channel) -> Self {
        PolicyClient {
            inner: PolicyServiceClient::new(channel),
            retry: RetryPolicy::default(),
        }
    }

    pub fn with_retry(mut self, retry: RetryPolicy) -> Self {
        self.retry = retry;
        self
    }

    /// The generated client, for calls this wrapper does not shape.
    pub fn raw(&self) -> PolicyServiceClient<Channel> {
        self.inner.clone()
    }

    pub async fn metadata(&mut self) -> Result<PolicyMetadata, Status> {
        Ok(self
            .inner
            .get_metadata(GetMetadataRequest {})
            .await?
            .into_inner())
    }

    /// Starts an episode with a server-made id.
    pub async fn start_episode(&mut self, instruction: &str) -> Result<Episode, Status> {
        self.start_episode_with_id(instruction, "").await
    }

    /// Starts an episode with the caller's id (`ALREADY_EXISTS` if that id is live).
    pub async fn start_episode_with_id(
        &mut self,
        instruction: &str,
        episode_id: &str,
    ) -> Result<Episode, Status> {
        let resp = self
            .inner
            .start_episode(StartEpisodeRequest {
                instruction: instruction.to_string(),
                episode_id: episode_id.to_string(),
            })
            .await?
            .into_inner();
        Ok(Episode {
            client: self.inner.clone(),
            retry: self.retry.clone(),
            id: resp.episode_id,
            history_length: resp.history_length,
            next_step: 0,
        })
    }
}

/// One robot episode on the server.
#[derive(Debug, Clone)]
pub struct Episode {
    client: PolicyServiceClient<Channel>,
    retry: RetryPolicy,
    id: String,
    history_length: u32,
    next_step: u64,
}

impl Episode {
    pub fn id(&self) -> &str {
        &self.id
    }

    pub fn history_length(&self) -> u32 {
        self.history_length
    }

    /// The step number the next [`Episode::act`] sends.
    pub fn next_step(&self) -> u64 {
        self.next_step
    }

    /// Sends the next step; on `UNAVAILABLE` waits and resends the same step (with backoff),
    /// up to the retry policy's attempts.
    pub async fn act(&mut self, observation: Observation) -> Result<ActResponse, Status> {
        let req = ActRequest {
            episode_id: self.id.clone(),
            step: self.next_step,
            observation: Some(observation),
        };
        let mut backoff = self.retry.first_backoff;
        let mut attempt = 1;
        loop {
            match self.client.act(req.clone()).await {
                Ok(resp) => {
                    self.next_step += 1;
                    return Ok(resp.into_inner());
                }
                Err(status)
                    if status.code() == Code::Unavailable && attempt < self.retry.attempts =>
                {
                    tracing::debug!(episode_id = %self.id, step = req.step, attempt, "act unavailable; retrying");
                    tokio::time::sleep(backoff).await;
                    backoff = (backoff * 2).min(self.retry.max_backoff);
                    attempt += 1;
                }
                Err(status) => return Err(status),
            }
        }
    }

    /// [`Episode::act`] from camera images and a state vector.
    pub async fn act_with(
        &mut self,
        images: impl IntoIterator<Item = (String, Image)>,
        state: &[f32],
    ) -> Result<ActResponse, Status> {
        self.act(observation(images, state)).await
    }

    /// Opens a `StreamAct` stream continuing this episode's step numbering.
    pub async fn stream(&mut self) -> Result<EpisodeStream<'_>, Status> {
        let (tx, rx) = mpsc::channel(4);
        let responses = self
            .client
            .stream_act(ReceiverStream::new(rx))
            .await?
            .into_inner();
        Ok(EpisodeStream {
            episode: self,
            tx,
            responses,
        })
    }

    /// Ends the episode; returns how many steps the server answered (replays not counted).
    pub async fn end(mut self) -> Result<u64, Status> {
        Ok(self
            .client
            .end_episode(EndEpisodeRequest {
                episode_id: self.id.clone(),
            })
            .await?
            .into_inner()
            .steps)
    }
}

/// An open `StreamAct` stream for one episode: each [`EpisodeStream::act`] sends the next step
/// and waits for its answer (answers come in order). Dropping it closes the stream.
pub struct EpisodeStream<'a> {
    episode: &'a mut Episode,
    tx: mpsc::Sender<ActRequest>,
    responses: Streaming<ActResponse>,
}

impl EpisodeStream<'_> {
    pub async fn act(&mut self, observation: Observation) -> Result<ActResponse, Status> {
        let req = ActRequest {
            episode_id: self.episode.id.clone(),
            step: self.episode.next_step,
            observation: Some(observation),
        };
        self.tx
            .send(req)
            .await
            .map_err(|_| Status::unavailable("the stream is closed"))?;
        match self.responses.message().await? {
            Some(resp) => {
                self.episode.next_step += 1;
                Ok(resp)
            }
            None => Err(Status::unavailable("the server closed the stream")),
        }
    }
}

/// An HWC RGB8 image without compression.
pub fn raw_rgb8(height: u32, width: u32, data: Vec<u8>) -> Image {
    Image {
        encoding: ImageEncoding::RawRgb8 as i32,
        height,
        width,
        data,
    }
}

/// An observation from (camera name, image) pairs and a FLOAT32 state vector.
pub fn observation(
    images: impl IntoIterator<Item = (String, Image)>,
    state: &[f32],
) -> Observation {
    Observation {
        images: images.into_iter().collect(),
        state: Some(Tensor {
            dtype: DType::Float32 as i32,
            shape: vec![state.len() as i64],
            data: state.iter().flat_map(|v| v.to_le_bytes()).collect(),
        }),
    }
}

/// The action chunk of an answer as `[action_horizon * action_dim]` floats, row-major;
/// `None` if the tensor is missing or not FLOAT32.
pub fn actions(resp: &ActResponse) -> Option<Vec<f32>> {
    let t = resp.actions.as_ref()?;
    if t.dtype != DType::Float32 as i32 || t.data.len() % 4 != 0 {
        return None;
    }
    Some(
        t.data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
    )
}
