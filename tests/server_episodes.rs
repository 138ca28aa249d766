//! Episode semantics through the real client: a whole episode, exactly-once replays, conflicts
//! and gaps, concurrency, and StreamAct equality with unary Act.

mod server_support;

use std::sync::Arc;
use std::time::Duration;

use hamlet::client::{actions, PolicyClient};
use hamlet::model::policy::Policy;
use hamlet::proto::v1::{ActRequest, PolicyMetadata};
use prost::Message;
use server_support::{
    frame, instruction, opts, policy, whole_chunk_policy, Slow, TestServer, INSTR,
};
use tonic::Code;

async fn meta(c: &mut PolicyClient) -> PolicyMetadata {
    c.metadata().await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_whole_episode() {
    let server = TestServer::start(opts()).await;
    let mut c = server.client().await;
    let m = meta(&mut c).await;
    let p = policy();
    let cfg = p.config();
    assert_eq!(m.model_name, cfg.model_name);
    assert_eq!(m.cameras.len(), cfg.embodiment.cameras.len());
    assert_eq!(m.cameras[0].name, cfg.embodiment.cameras[0].name);
    assert_eq!(m.state_dim as usize, cfg.embodiment.state_dim);
    assert_eq!(m.action_dim as usize, cfg.embodiment.action_dim);
    // The chunk a call returns: the checkpoint's actions per call (the whole chunk if unset).
    assert_eq!(m.action_horizon as usize, p.actions_per_call());
    assert_eq!(m.history_length as usize, p.history_length());
    assert_eq!(m.moment_tokens as usize, cfg.hamlet.moment_tokens);
    assert_eq!(m.memory_mode, p.memory_mode().as_str());
    assert_eq!(m.state_names, cfg.embodiment.state_names);
    assert_eq!(m.action_names, cfg.embodiment.action_names);
    assert_eq!(m.instructions, cfg.embodiment.instructions);

    let mut ep = c.start_episode(INSTR).await.unwrap();
    assert!(!ep.id().is_empty());
    assert_eq!(ep.history_length(), m.history_length);
    // The history reads every `stride`-th call (1 when whole chunks are served).
    let stride = (cfg.action_head.action_horizon / p.actions_per_call()) as u64;
    let steps = m.history_length as u64 * stride + 3;
    for t in 0..steps {
        let r = ep.act(frame(&m, t)).await.unwrap();
        assert_eq!(r.step, t);
        assert_eq!(r.episode_id, ep.id());
        assert!(!r.replayed);
        assert_eq!(
            r.history_filled as u64,
            (t / stride + 1).min(m.history_length as u64)
        );
        let a = r.actions.as_ref().unwrap();
        assert_eq!(a.shape, vec![m.action_horizon as i64, m.action_dim as i64]);
        let v = actions(&r).unwrap();
        assert_eq!(v.len(), (m.action_horizon * m.action_dim) as usize);
        assert!(v.iter().all(|x| x.is_finite()));
        let timing = r.timing.unwrap();
        assert!(timing.total_ms > 0.0 && timing.total_ms >= timing.backbone_ms);
    }
    let id = ep.id().to_string();
    assert_eq!(ep.end().await.unwrap(), steps);
    let e = c.start_episode_with_id(INSTR, &id).await.map(|_| ());
    assert!(e.is_ok(), "an ended id can be reused: {e:?}");
    server.stop().await.unwrap();
}

/// `--actions-per-call 8` on a 16-action model (the built-in model recommends 4): metadata and
/// every answer say 8 actions, and the history fills one entry per 2 calls (one per 16
/// executed steps, as trained).
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_chosen_actions_per_call_is_served_and_reported() {
    let mut half = Policy::builtin(None).unwrap();
    assert_ne!(
        half.actions_per_call(),
        8,
        "the test must change the setting"
    );
    half.set_actions_per_call(8).unwrap();
    let half = Arc::new(half);
    let server = TestServer::start_with(half.clone(), half, opts()).await;
    let mut c = server.client().await;
    let m = meta(&mut c).await;
    assert_eq!(m.action_horizon, 8);
    let mut ep = c.start_episode(INSTR).await.unwrap();
    let mut filled = Vec::new();
    for t in 0..6 {
        let r = ep.act(frame(&m, t)).await.unwrap();
        assert_eq!(
            r.actions.as_ref().unwrap().shape,
            vec![8, m.action_dim as i64]
        );
        filled.push(r.history_filled);
    }
    assert_eq!(filled, vec![1, 1, 2, 2, 3, 3]);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn retries_replay_identical_bytes_and_leave_memory_alone() {
    let server = TestServer::start(opts()).await;
    let mut c = server.client().await;
    let m = meta(&mut c).await;
    let mut raw = c.raw();

    // With retries of every step.
    let mut ep = c.start_episode_with_id(INSTR, "replay").await.unwrap();
    let mut with_retries = Vec::new();
    for t in 0..5 {
        let first = ep.act(frame(&m, t)).await.unwrap();
        for _ in 0..2 {
            let again = raw
                .act(ActRequest {
                    episode_id: "replay".into(),
                    step: t,
                    observation: Some(frame(&m, t)),
                })
                .await
                .unwrap()
                .into_inner();
            assert!(again.replayed);
            let mut unflagged = again.clone();
            unflagged.replayed = false;
            assert_eq!(
                unflagged.encode_to_vec(),
                first.encode_to_vec(),
                "step {t}: replay differs"
            );
        }
        with_retries.push(actions(&first).unwrap());
    }
    assert_eq!(ep.end().await.unwrap(), 5, "replays are not counted");

    // The same id again without retries: identical answers, so replays never touched memory.
    let mut ep = c.start_episode_with_id(INSTR, "replay").await.unwrap();
    for t in 0..5 {
        let r = ep.act(frame(&m, t)).await.unwrap();
        assert_eq!(actions(&r).unwrap(), with_retries[t as usize], "step {t}");
    }
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn conflicts_and_gaps_name_the_expected_step() {
    // Whole chunks, so that `history_filled` shows each call that advanced the memory.
    let p = whole_chunk_policy();
    let server = TestServer::start_with(p.clone(), p, opts()).await;
    let mut c = server.client().await;
    let m = meta(&mut c).await;
    let mut raw = c.raw();
    let mut ep = c.start_episode_with_id(INSTR, "gaps").await.unwrap();
    let act = |step: u64, seed: u64| ActRequest {
        episode_id: "gaps".into(),
        step,
        observation: Some(frame(&m, seed)),
    };

    let e = raw.act(act(1, 1)).await.unwrap_err();
    assert_eq!(e.code(), Code::FailedPrecondition);
    assert!(e.message().contains("expected step 0"), "{}", e.message());

    ep.act(frame(&m, 0)).await.unwrap();
    let e = raw.act(act(0, 99)).await.unwrap_err();
    assert_eq!(e.code(), Code::FailedPrecondition);
    assert!(
        e.message().contains("different observation") && e.message().contains("expected step 1"),
        "{}",
        e.message()
    );
    for bad in [2u64, 7, u64::MAX] {
        let e = raw.act(act(bad, 1)).await.unwrap_err();
        assert_eq!(e.code(), Code::FailedPrecondition);
        assert!(e.message().contains("expected step 1"), "{}", e.message());
    }
    // None of that advanced the episode.
    let r = ep.act(frame(&m, 1)).await.unwrap();
    assert_eq!((r.step, r.history_filled), (1, 2.min(m.history_length)));
    server.stop().await.unwrap();
}

/// Same episodes (ids, instructions, frames), once concurrently and once one after another.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn concurrent_episodes_match_sequential_ones() {
    const N: usize = 32;
    const STEPS: u64 = 4;
    let mut o = opts();
    o.engine.max_batch = 8;
    o.engine.queue_depth = 256;
    let server = TestServer::start(o).await;
    let mut c = server.client().await;
    let m = meta(&mut c).await;

    async fn run(c: PolicyClient, m: PolicyMetadata, i: usize) -> Vec<Vec<f32>> {
        let mut c = c;
        let mut ep = c
            .start_episode_with_id(&instruction(i), &format!("ep-{i}"))
            .await
            .unwrap();
        let mut out = Vec::new();
        for t in 0..STEPS {
            out.push(actions(&ep.act(frame(&m, 1000 * i as u64 + t)).await.unwrap()).unwrap());
        }
        ep.end().await.unwrap();
        out
    }

    let tasks: Vec<_> = (0..N)
        .map(|i| tokio::spawn(run(c.clone(), m.clone(), i)))
        .collect();
    let mut concurrent = Vec::new();
    for t in tasks {
        concurrent.push(t.await.unwrap());
    }
    let mut sequential = Vec::new();
    for i in 0..N {
        sequential.push(run(c.clone(), m.clone(), i).await);
    }
    let mut worst = 0f32;
    for (a, b) in concurrent.iter().flatten().zip(sequential.iter().flatten()) {
        for (x, y) in a.iter().zip(b) {
            worst = worst.max((x - y).abs() / (1.0 + y.abs()));
        }
    }
    eprintln!("largest relative difference, concurrent vs sequential: {worst:e}");
    // Batched and single steps may sum in a different order: allow float rounding only.
    assert!(
        worst <= 1e-4,
        "concurrent and sequential actions differ by {worst}"
    );
    let text = server.metrics().await;
    assert!(server_support::metric(&text, "hamlet_batch_size_count") > 0.0);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn stream_act_answers_like_unary_act() {
    let server = TestServer::start(opts()).await;
    let mut c = server.client().await;
    let m = meta(&mut c).await;

    let mut ep = c.start_episode_with_id(INSTR, "stream").await.unwrap();
    let mut unary = Vec::new();
    for t in 0..6 {
        unary.push(ep.act(frame(&m, t)).await.unwrap());
    }
    ep.end().await.unwrap();

    // All streamed.
    let mut ep = c.start_episode_with_id(INSTR, "stream").await.unwrap();
    {
        let mut s = ep.stream().await.unwrap();
        for t in 0..6 {
            let r = s.act(frame(&m, t)).await.unwrap();
            assert_eq!(r.step, t);
            assert_eq!(r.actions, unary[t as usize].actions, "step {t}");
            assert_eq!(r.history_filled, unary[t as usize].history_filled);
        }
    }
    ep.end().await.unwrap();

    // Mixed: unary, then a stream continuing the numbering, then unary again.
    let mut ep = c.start_episode_with_id(INSTR, "stream").await.unwrap();
    for t in 0..2 {
        assert_eq!(
            ep.act(frame(&m, t)).await.unwrap().actions,
            unary[t as usize].actions
        );
    }
    {
        let mut s = ep.stream().await.unwrap();
        for t in 2..4 {
            assert_eq!(
                s.act(frame(&m, t)).await.unwrap().actions,
                unary[t as usize].actions
            );
        }
    }
    for t in 4..6 {
        assert_eq!(
            ep.act(frame(&m, t)).await.unwrap().actions,
            unary[t as usize].actions
        );
    }

    // An error ends the stream with its status; the episode carries on.
    {
        let mut s = ep.stream().await.unwrap();
        let mut bad = frame(&m, 6);
        bad.images.clear();
        let e = s.act(bad).await.unwrap_err();
        assert_eq!(e.code(), Code::InvalidArgument);
    }
    assert_eq!(ep.act(frame(&m, 6)).await.unwrap().step, 6);
    server.stop().await.unwrap();
}

/// A retry sent while the original is still computing waits for it and replays its answer.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_retry_racing_its_original_is_answered_once() {
    // Whole chunks, so that `history_filled` shows each call that advanced the memory.
    let p = whole_chunk_policy();
    let server = TestServer::start_with(
        p.clone(),
        std::sync::Arc::new(Slow(p, Duration::from_millis(200))),
        opts(),
    )
    .await;
    let mut c = server.client().await;
    let m = meta(&mut c).await;
    let _ep = c.start_episode_with_id(INSTR, "race").await.unwrap();
    let req = ActRequest {
        episode_id: "race".into(),
        step: 0,
        observation: Some(frame(&m, 0)),
    };
    let (mut r1, mut r2) = (c.raw(), c.raw());
    let (q1, q2) = (req.clone(), req.clone());
    let a = tokio::spawn(async move { r1.act(q1).await });
    tokio::time::sleep(Duration::from_millis(50)).await;
    let b = tokio::spawn(async move { r2.act(q2).await });
    let (a, b) = (
        a.await.unwrap().unwrap().into_inner(),
        b.await.unwrap().unwrap().into_inner(),
    );
    assert!(!a.replayed && b.replayed);
    assert_eq!(a.actions, b.actions);
    let mut raw = c.raw();
    let next = raw
        .act(ActRequest { step: 1, ..req })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(next.history_filled, 2.min(m.history_length));
    server.stop().await.unwrap();
}
