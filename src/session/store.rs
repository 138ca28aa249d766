//! The episode store: every live episode's instruction tokens, step counter, last answer (for
//! exactly-once retries) and [`EpisodeMemory`], in a concurrent map.
//!
//! Lifecycle: an idle episode expires after a TTL (a background sweeper, plus a check on each
//! access so expiry never depends on sweep timing); at capacity the least-recently-used idle
//! episode is evicted; ids of recently ended, expired and evicted episodes are remembered in a
//! bounded set so that `NOT_FOUND` can say which happened.
//!
//! Concurrency: no lock is held across an `.await` or a forward pass. [`EpisodeStore::begin_step`]
//! marks the episode busy and hands out a [`StepTicket`] with a clone of its memory (cheap: the
//! tensors are shared); the caller steps the model and commits the advanced memory with
//! [`StepTicket::commit`]. A second call for a busy episode gets [`Begin::Wait`] and re-checks
//! once the first finishes, so a retry racing its original ends as a replay, and memory is
//! advanced exactly once. A ticket dropped without commit (client gone, model error) frees the
//! episode and leaves its memory untouched. Busy episodes are never expired or evicted.

use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use dashmap::DashMap;
use tokio::sync::watch;

use crate::metrics::Metrics;
use crate::proto::v1::ActResponse;
use crate::service::validation::ObservationDigest;
use crate::session::EpisodeMemory;

#[derive(Debug, Clone)]
pub struct StoreConfig {
    /// Live episodes at most; at this bound a new episode evicts the least-recently-used idle one.
    pub max_episodes: usize,
    /// An episode untouched this long is removed. `Duration::ZERO` disables expiry.
    pub ttl: Duration,
    /// How many removed ids are remembered to explain `NOT_FOUND`.
    pub remembered_ids: usize,
}

impl Default for StoreConfig {
    fn default() -> Self {
        StoreConfig {
            max_episodes: 1024,
            ttl: Duration::from_secs(300),
            remembered_ids: 16_384,
        }
    }
}

/// Why an episode left the store.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    Ended,
    Expired,
    Evicted,
}

impl EndReason {
    /// The `reason` label of `hamlet_episodes_ended_total`.
    pub fn as_str(&self) -> &'static str {
        match self {
            EndReason::Ended => "ended",
            EndReason::Expired => "expired",
            EndReason::Evicted => "evicted",
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StoreError {
    #[error("episode_id {id:?} is unknown; call StartEpisode first")]
    Unknown { id: String },
    #[error("episode_id {id:?} was ended by EndEpisode; start a new episode")]
    Ended { id: String },
    #[error("episode_id {id:?} expired after {ttl_secs:.3}s idle; start a new episode")]
    Expired { id: String, ttl_secs: f64 },
    #[error("episode_id {id:?} was evicted (least recently used) when the server reached its capacity of {max} episodes; start a new episode")]
    Evicted { id: String, max: usize },
    #[error("episode_id {id:?} is already live; end it first or use another id")]
    AlreadyExists { id: String },
    #[error("session capacity of {max} episodes reached and every episode has a step in flight; retry later")]
    AtCapacity { max: usize },
    #[error("step {step} of episode {id:?} was already answered for a different observation; expected step {expected} (or a retry of step {step} with the same observation)")]
    StepConflict {
        id: String,
        step: u64,
        expected: u64,
    },
    #[error("step {got} of episode {id:?} is out of order; expected step {expected}{retry}")]
    StepOutOfOrder {
        id: String,
        got: u64,
        expected: u64,
        retry: String,
    },
}

/// The last answered step, kept to replay it byte for byte.
#[derive(Debug, Clone)]
struct LastAnswer {
    step: u64,
    digest: ObservationDigest,
    response: ActResponse,
}

#[derive(Debug)]
struct Episode {
    /// Distinguishes this episode from a later one reusing its id.
    generation: u64,
    tokens: Arc<[u32]>,
    next_step: u64,
    answered: u64,
    last: Option<LastAnswer>,
    memory: EpisodeMemory,
    last_used: Instant,
    /// Set while a step is computed; waiters watch the channel close.
    in_flight: Option<watch::Receiver<()>>,
}

/// Removed ids, oldest forgotten first. Sequence numbers keep a re-used id's older queue
/// entry from forgetting its newer record.
#[derive(Debug, Default)]
struct Recent {
    map: HashMap<String, (EndReason, u64)>,
    order: VecDeque<(String, u64)>,
    seq: u64,
}

struct Inner {
    cfg: StoreConfig,
    episodes: DashMap<String, Episode>,
    recent: Mutex<Recent>,
    /// Serializes StartEpisode so the capacity check and the insert are one step.
    start_lock: Mutex<()>,
    next_generation: std::sync::atomic::AtomicU64,
    metrics: Arc<Metrics>,
}

/// What [`EpisodeStore::begin_step`] decided.
pub enum Begin {
    /// A retry of the last answered step with the same observation: its answer, `replayed` set.
    Replay(ActResponse),
    /// Another call for this episode is in flight: await `changed()` (it returns when that call
    /// finishes either way), then call `begin_step` again.
    Wait(watch::Receiver<()>),
    /// The caller computes this step and commits it.
    Compute(StepTicket),
}

/// The right to compute one step of one episode. Dropping it without [`StepTicket::commit`]
/// leaves the episode as it was.
pub struct StepTicket {
    inner: Arc<Inner>,
    id: String,
    generation: u64,
    step: u64,
    digest: ObservationDigest,
    tokens: Arc<[u32]>,
    memory: Option<EpisodeMemory>,
    committed: bool,
    /// Dropped after `Drop::drop` has cleared the busy mark, which wakes the waiters.
    _done: watch::Sender<()>,
}

impl StepTicket {
    pub fn episode_id(&self) -> &str {
        &self.id
    }

    pub fn step(&self) -> u64 {
        self.step
    }

    pub fn tokens(&self) -> &[u32] {
        &self.tokens
    }

    /// The episode's memory as of this step (a clone; the store keeps its own until commit).
    pub fn take_memory(&mut self) -> Option<EpisodeMemory> {
        self.memory.take()
    }

    /// Stores the advanced memory and the answer; fails if the episode was ended or removed
    /// while the step was computed (then the answer is not given to the client either).
    pub fn commit(
        mut self,
        memory: EpisodeMemory,
        response: ActResponse,
    ) -> Result<(), StoreError> {
        let now = Instant::now();
        let result = match self.inner.episodes.get_mut(&self.id) {
            Some(mut ep) if ep.generation == self.generation => {
                let delta = memory.bytes() as i64 - ep.memory.bytes() as i64;
                self.inner.metrics.episode_memory_bytes.add(delta);
                ep.memory = memory;
                ep.next_step = self.step + 1;
                ep.answered += 1;
                ep.last = Some(LastAnswer {
                    step: self.step,
                    digest: self.digest,
                    response,
                });
                ep.in_flight = None;
                ep.last_used = now;
                Ok(())
            }
            _ => Err(()),
        };
        match result {
            Ok(()) => {
                self.committed = true;
                Ok(())
            }
            Err(()) => Err(self.inner.not_found(&self.id)),
        }
    }
}

impl Drop for StepTicket {
    fn drop(&mut self) {
        if self.committed {
            return;
        }
        if let Some(mut ep) = self.inner.episodes.get_mut(&self.id) {
            if ep.generation == self.generation {
                ep.in_flight = None;
                ep.last_used = Instant::now();
            }
        }
    }
}

/// Cheap to clone; all clones share one store.
#[derive(Clone)]
pub struct EpisodeStore {
    inner: Arc<Inner>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding these locks cannot leave their data inconsistent (single inserts
    // and removals), so a poisoned lock is still usable.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Inner {
    fn expired(&self, ep: &Episode, now: Instant) -> bool {
        !self.cfg.ttl.is_zero()
            && ep.in_flight.is_none()
            && now.duration_since(ep.last_used) >= self.cfg.ttl
    }

    fn not_found(&self, id: &str) -> StoreError {
        let reason = lock(&self.recent).map.get(id).map(|(r, _)| *r);
        let id = id.to_string();
        match reason {
            None => StoreError::Unknown { id },
            Some(EndReason::Ended) => StoreError::Ended { id },
            Some(EndReason::Expired) => StoreError::Expired {
                id,
                ttl_secs: self.cfg.ttl.as_secs_f64(),
            },
            Some(EndReason::Evicted) => StoreError::Evicted {
                id,
                max: self.cfg.max_episodes,
            },
        }
    }

    /// Bookkeeping for an episode that has just left the map. Must not be called while a
    /// reference into the map is held (it reads the map's length).
    fn removed(&self, id: &str, ep: &Episode, reason: EndReason) {
        self.metrics
            .episode_memory_bytes
            .sub(ep.memory.bytes() as i64);
        self.metrics.count_ended(reason.as_str());
        self.metrics.episodes_active.set(self.episodes.len() as i64);
        let mut recent = lock(&self.recent);
        recent.seq += 1;
        let seq = recent.seq;
        recent.map.insert(id.to_string(), (reason, seq));
        recent.order.push_back((id.to_string(), seq));
        while recent.order.len() > self.cfg.remembered_ids.max(1) {
            if let Some((old, old_seq)) = recent.order.pop_front() {
                if recent.map.get(&old).is_some_and(|(_, s)| *s == old_seq) {
                    recent.map.remove(&old);
                }
            }
        }
    }

    /// Removes `id` if it is (still) the given generation, idle and past its TTL.
    fn expire_one(&self, id: &str, generation: u64) -> bool {
        let now = Instant::now();
        match self.episodes.remove_if(id, |_, ep| {
            ep.generation == generation && self.expired(ep, now)
        }) {
            Some((id, ep)) => {
                self.removed(&id, &ep, EndReason::Expired);
                true
            }
            None => false,
        }
    }
}

impl EpisodeStore {
    pub fn new(cfg: StoreConfig, metrics: Arc<Metrics>) -> Self {
        metrics.episodes_active.set(0);
        EpisodeStore {
            inner: Arc::new(Inner {
                cfg,
                episodes: DashMap::new(),
                recent: Mutex::new(Recent::default()),
                start_lock: Mutex::new(()),
                next_generation: std::sync::atomic::AtomicU64::new(1),
                metrics,
            }),
        }
    }

    pub fn config(&self) -> &StoreConfig {
        &self.inner.cfg
    }

    pub fn len(&self) -> usize {
        self.inner.episodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.inner.episodes.is_empty()
    }

    /// Opens an episode. Returns the id of an episode evicted to make room, if any.
    pub fn start(
        &self,
        id: &str,
        tokens: Vec<u32>,
        memory: EpisodeMemory,
    ) -> Result<Option<String>, StoreError> {
        let inner = &self.inner;
        let _serial = lock(&inner.start_lock);
        let existing = inner
            .episodes
            .get(id)
            .map(|ep| (ep.generation, inner.expired(&ep, Instant::now())));
        match existing {
            Some((generation, true)) => {
                inner.expire_one(id, generation);
            }
            Some((_, false)) => return Err(StoreError::AlreadyExists { id: id.to_string() }),
            None => {}
        }
        let mut evicted = None;
        if inner.episodes.len() >= inner.cfg.max_episodes {
            // Expired episodes leave as expired, not as evicted.
            self.sweep_expired();
        }
        while inner.episodes.len() >= inner.cfg.max_episodes {
            let victim = inner
                .episodes
                .iter()
                .filter(|e| e.in_flight.is_none())
                .min_by_key(|e| e.last_used)
                .map(|e| (e.key().clone(), e.generation));
            let Some((victim, generation)) = victim else {
                return Err(StoreError::AtCapacity {
                    max: inner.cfg.max_episodes,
                });
            };
            if let Some((vid, ep)) = inner.episodes.remove_if(&victim, |_, ep| {
                ep.generation == generation && ep.in_flight.is_none()
            }) {
                inner.removed(&vid, &ep, EndReason::Evicted);
                tracing::info!(episode_id = %vid, "evicted least-recently-used episode at capacity");
                evicted = Some(vid);
            }
        }
        let generation = inner
            .next_generation
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        inner
            .metrics
            .episode_memory_bytes
            .add(memory.bytes() as i64);
        inner.episodes.insert(
            id.to_string(),
            Episode {
                generation,
                tokens: tokens.into(),
                next_step: 0,
                answered: 0,
                last: None,
                memory,
                last_used: Instant::now(),
                in_flight: None,
            },
        );
        lock(&inner.recent).map.remove(id);
        inner
            .metrics
            .episodes_active
            .set(inner.episodes.len() as i64);
        Ok(evicted)
    }

    /// Decides what an Act call for (`id`, `step`) with an observation of `digest` does.
    pub fn begin_step(
        &self,
        id: &str,
        step: u64,
        digest: ObservationDigest,
    ) -> Result<Begin, StoreError> {
        let inner = &self.inner;
        let now = Instant::now();
        let stale = {
            let Some(mut ep) = inner.episodes.get_mut(id) else {
                return Err(inner.not_found(id));
            };
            if inner.expired(&ep, now) {
                Some(ep.generation)
            } else {
                if let Some(done) = &ep.in_flight {
                    return Ok(Begin::Wait(done.clone()));
                }
                ep.last_used = now;
                if step == ep.next_step {
                    let (tx, rx) = watch::channel(());
                    ep.in_flight = Some(rx);
                    return Ok(Begin::Compute(StepTicket {
                        inner: inner.clone(),
                        id: id.to_string(),
                        generation: ep.generation,
                        step,
                        digest,
                        tokens: ep.tokens.clone(),
                        memory: Some(ep.memory.clone()),
                        committed: false,
                        _done: tx,
                    }));
                }
                if let Some(last) = &ep.last {
                    if last.step == step {
                        if last.digest == digest {
                            let mut response = last.response.clone();
                            response.replayed = true;
                            return Ok(Begin::Replay(response));
                        }
                        return Err(StoreError::StepConflict {
                            id: id.to_string(),
                            step,
                            expected: ep.next_step,
                        });
                    }
                }
                let retry = match &ep.last {
                    Some(last) => format!(" (or {} to retry the last answered step)", last.step),
                    None => String::new(),
                };
                return Err(StoreError::StepOutOfOrder {
                    id: id.to_string(),
                    got: step,
                    expected: ep.next_step,
                    retry,
                });
            }
        };
        if let Some(generation) = stale {
            inner.expire_one(id, generation);
        }
        Err(inner.not_found(id))
    }

    /// Ends an episode; returns how many steps it answered (replays not counted).
    pub fn end(&self, id: &str) -> Result<u64, StoreError> {
        let inner = &self.inner;
        let now = Instant::now();
        let stale = inner
            .episodes
            .get(id)
            .map(|ep| (ep.generation, inner.expired(&ep, now)));
        match stale {
            None => Err(inner.not_found(id)),
            Some((generation, true)) => {
                inner.expire_one(id, generation);
                Err(inner.not_found(id))
            }
            Some((generation, false)) => match inner
                .episodes
                .remove_if(id, |_, ep| ep.generation == generation)
            {
                Some((id, ep)) => {
                    inner.removed(&id, &ep, EndReason::Ended);
                    Ok(ep.answered)
                }
                None => Err(inner.not_found(id)),
            },
        }
    }

    /// Removes every idle episode past its TTL; returns how many.
    pub fn sweep_expired(&self) -> usize {
        let inner = &self.inner;
        if inner.cfg.ttl.is_zero() {
            return 0;
        }
        let now = Instant::now();
        let stale: Vec<(String, u64)> = inner
            .episodes
            .iter()
            .filter(|e| inner.expired(e.value(), now))
            .map(|e| (e.key().clone(), e.generation))
            .collect();
        stale
            .into_iter()
            .filter(|(id, generation)| inner.expire_one(id, *generation))
            .count()
    }

    /// Sweeps expired episodes every quarter TTL (between 10 ms and 5 s) until `shutdown` fires.
    pub async fn run_sweeper(self, mut shutdown: watch::Receiver<bool>) {
        if self.inner.cfg.ttl.is_zero() {
            return;
        }
        let period =
            (self.inner.cfg.ttl / 4).clamp(Duration::from_millis(10), Duration::from_secs(5));
        let mut tick = tokio::time::interval(period);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tokio::select! {
                _ = tick.tick() => {
                    let n = self.sweep_expired();
                    if n > 0 {
                        tracing::info!(expired = n, "expired idle episodes");
                    }
                }
                _ = shutdown.changed() => return,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::{test_info, Metrics};
    use candle_core::{Device, Tensor};

    fn store(max: usize, ttl_ms: u64) -> (EpisodeStore, Arc<Metrics>) {
        let m = Arc::new(Metrics::new(&test_info()).unwrap());
        let cfg = StoreConfig {
            max_episodes: max,
            ttl: Duration::from_millis(ttl_ms),
            remembered_ids: 4,
        };
        (EpisodeStore::new(cfg, m.clone()), m)
    }

    const D: ObservationDigest = ObservationDigest(1, 2);
    const D2: ObservationDigest = ObservationDigest(3, 4);

    fn resp(step: u64) -> ActResponse {
        ActResponse {
            episode_id: "e".into(),
            step,
            ..Default::default()
        }
    }

    fn compute(s: &EpisodeStore, id: &str, step: u64, d: ObservationDigest) -> StepTicket {
        match s.begin_step(id, step, d).unwrap() {
            Begin::Compute(t) => t,
            _ => panic!("expected compute"),
        }
    }

    fn advanced(mut t: StepTicket) -> (StepTicket, EpisodeMemory) {
        let mut m = t.take_memory().unwrap();
        m.push(Tensor::zeros((2, 2), candle_core::DType::F32, &Device::Cpu).unwrap());
        (t, m)
    }

    #[test]
    fn steps_replays_conflicts_and_gaps() {
        let (s, m) = store(4, 0);
        s.start("e", vec![1, 2], EpisodeMemory::new(2)).unwrap();
        assert!(matches!(
            s.begin_step("e", 1, D),
            Err(StoreError::StepOutOfOrder { expected: 0, .. })
        ));
        let (t, mem) = advanced(compute(&s, "e", 0, D));
        assert_eq!(t.tokens(), &[1, 2]);
        t.commit(mem, resp(0)).unwrap();
        assert_eq!(m.episode_memory_bytes.get(), 2 * 16);
        match s.begin_step("e", 0, D).unwrap() {
            Begin::Replay(r) => assert!(r.replayed && r.step == 0),
            _ => panic!("expected replay"),
        }
        let e = s.begin_step("e", 0, D2).err().unwrap();
        assert!(e.to_string().contains("expected step 1"), "{e}");
        let e = s.begin_step("e", 5, D).err().unwrap();
        assert!(
            e.to_string().contains("expected step 1 (or 0 to retry"),
            "{e}"
        );
        let (t, mem) = advanced(compute(&s, "e", 1, D));
        t.commit(mem, resp(1)).unwrap();
        assert_eq!(s.end("e").unwrap(), 2);
        assert_eq!(m.episode_memory_bytes.get(), 0);
        assert!(matches!(s.end("e"), Err(StoreError::Ended { .. })));
        assert!(matches!(
            s.begin_step("x", 0, D),
            Err(StoreError::Unknown { .. })
        ));
    }

    #[test]
    fn busy_episode_waits_and_a_dropped_ticket_changes_nothing() {
        let (s, _) = store(4, 0);
        s.start("e", vec![], EpisodeMemory::new(2)).unwrap();
        let t = compute(&s, "e", 0, D);
        let Ok(Begin::Wait(rx)) = s.begin_step("e", 0, D) else {
            panic!("expected wait")
        };
        drop(t);
        assert!(rx.has_changed().is_err(), "waiter must see the ticket go");
        // Not committed: step 0 is still the next step, memory untouched.
        let mut t = compute(&s, "e", 0, D);
        assert!(t.take_memory().unwrap().is_empty());
    }

    #[test]
    fn already_exists_then_reuse_after_end() {
        let (s, _) = store(4, 0);
        s.start("e", vec![], EpisodeMemory::new(1)).unwrap();
        assert!(matches!(
            s.start("e", vec![], EpisodeMemory::new(1)),
            Err(StoreError::AlreadyExists { .. })
        ));
        s.end("e").unwrap();
        s.start("e", vec![], EpisodeMemory::new(1)).unwrap();
        assert!(matches!(s.begin_step("e", 0, D), Ok(Begin::Compute(_))));
    }

    #[test]
    fn eviction_picks_the_least_recently_used_idle_episode() {
        let (s, m) = store(2, 0);
        s.start("a", vec![], EpisodeMemory::new(1)).unwrap();
        std::thread::sleep(Duration::from_millis(2));
        s.start("b", vec![], EpisodeMemory::new(1)).unwrap();
        std::thread::sleep(Duration::from_millis(2));
        // Touch "a": "b" becomes the least recently used.
        let t = compute(&s, "a", 0, D);
        drop(t);
        assert_eq!(
            s.start("c", vec![], EpisodeMemory::new(1))
                .unwrap()
                .as_deref(),
            Some("b")
        );
        assert!(matches!(
            s.begin_step("b", 0, D),
            Err(StoreError::Evicted { max: 2, .. })
        ));
        // Both live episodes busy: no room.
        let _ta = compute(&s, "a", 0, D);
        let _tc = compute(&s, "c", 0, D);
        assert!(matches!(
            s.start("d", vec![], EpisodeMemory::new(1)),
            Err(StoreError::AtCapacity { max: 2 })
        ));
        assert_eq!(m.episodes_ended.with_label_values(&["evicted"]).get(), 1);
        assert_eq!(m.episodes_active.get(), 2);
    }

    #[test]
    fn expiry_on_access_and_by_sweep() {
        let (s, m) = store(8, 30);
        s.start("a", vec![], EpisodeMemory::new(1)).unwrap();
        s.start("b", vec![], EpisodeMemory::new(1)).unwrap();
        std::thread::sleep(Duration::from_millis(40));
        let e = s.begin_step("a", 0, D).err().unwrap();
        assert!(matches!(e, StoreError::Expired { .. }), "{e}");
        assert!(e.to_string().contains("expired after 0.030s idle"));
        assert_eq!(s.sweep_expired(), 1);
        assert!(matches!(s.end("b"), Err(StoreError::Expired { .. })));
        assert_eq!(m.episodes_ended.with_label_values(&["expired"]).get(), 2);
        assert!(s.is_empty());
    }

    #[test]
    fn remembered_ids_are_bounded() {
        let (s, _) = store(100, 0);
        for i in 0..10 {
            s.start(&format!("e{i}"), vec![], EpisodeMemory::new(1))
                .unwrap();
            s.end(&format!("e{i}")).unwrap();
        }
        assert!(matches!(s.end("e9"), Err(StoreError::Ended { .. })));
        assert!(matches!(s.end("e0"), Err(StoreError::Unknown { .. })));
        assert!(lock(&s.inner.recent).map.len() <= 4);
    }
}
