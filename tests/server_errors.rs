//! Every error class of the contract, through the real client, with messages that name the
//! field and the expected value.

mod server_support;

use std::sync::Arc;
use std::time::Duration;

use hamlet::client::raw_rgb8;
use hamlet::proto::v1::{
    ActRequest, DType, EndEpisodeRequest, Image, ImageEncoding, StartEpisodeRequest, Tensor,
};
use server_support::{frame, opts, policy, Slow, TestServer, INSTR};
use tonic::{Code, Status};

fn expect(r: Result<impl std::fmt::Debug, Status>, code: Code, needles: &[&str]) {
    let e = r.expect_err("call should fail");
    assert_eq!(e.code(), code, "{}", e.message());
    for n in needles {
        assert!(e.message().contains(n), "{:?} lacks {n:?}", e.message());
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn invalid_arguments_name_field_and_expected_value() {
    let mut o = opts();
    o.max_message_bytes = 1 << 20;
    let server = TestServer::start(o).await;
    let mut c = server.client().await;
    let m = c.metadata().await.unwrap();
    let mut raw = c.raw();
    let cam = m.cameras[0].clone();
    let dims = format!("{}x{}", cam.height, cam.width);

    let start = |instruction: &str, id: &str| StartEpisodeRequest {
        instruction: instruction.into(),
        episode_id: id.into(),
    };
    expect(
        raw.start_episode(start("", "x")).await,
        Code::InvalidArgument,
        &["instruction is empty"],
    );
    expect(
        raw.start_episode(start("   ", "x")).await,
        Code::InvalidArgument,
        &["instruction"],
    );
    expect(
        raw.start_episode(start("pick up the zebra", "x")).await,
        Code::InvalidArgument,
        &["instruction", "\"zebra\""],
    );
    expect(
        raw.start_episode(start(INSTR, &"x".repeat(200))).await,
        Code::InvalidArgument,
        &["episode_id", "1 to 128 bytes"],
    );

    c.start_episode_with_id(INSTR, "bad").await.unwrap();
    let act = |f: &dyn Fn(&mut hamlet::proto::v1::Observation)| {
        let mut o = frame(&m, 0);
        f(&mut o);
        ActRequest {
            episode_id: "bad".into(),
            step: 0,
            observation: Some(o),
        }
    };
    let cases: Vec<(ActRequest, Vec<String>)> = vec![
        (
            ActRequest {
                observation: None,
                ..act(&|_| {})
            },
            vec!["observation is required".into()],
        ),
        (
            act(&|o| {
                o.images.remove(&cam.name);
            }),
            vec![
                format!("no camera {:?}", cam.name),
                "expected cameras".into(),
            ],
        ),
        (
            act(&|o| {
                o.images
                    .insert("thermal".into(), raw_rgb8(2, 2, vec![0; 12]));
            }),
            vec!["unknown camera \"thermal\"".into()],
        ),
        (
            act(&|o| {
                o.images.insert(
                    cam.name.clone(),
                    raw_rgb8(
                        cam.height + 1,
                        cam.width,
                        vec![0; ((cam.height + 1) * cam.width * 3) as usize],
                    ),
                );
            }),
            vec![format!("expected {dims}")],
        ),
        (
            act(&|o| {
                o.images.insert(
                    cam.name.clone(),
                    raw_rgb8(
                        cam.height,
                        cam.width,
                        vec![0; (cam.height * cam.width * 4) as usize],
                    ),
                );
            }),
            vec![
                format!("expected {}", cam.height * cam.width * 3),
                "alpha".into(),
            ],
        ),
        (
            act(&|o| {
                o.images.insert(
                    cam.name.clone(),
                    Image {
                        encoding: ImageEncoding::Png as i32,
                        height: 0,
                        width: 0,
                        data: vec![1, 2, 3, 4],
                    },
                );
            }),
            vec!["not a valid PNG".into()],
        ),
        (
            act(&|o| {
                o.images.insert(
                    cam.name.clone(),
                    Image {
                        encoding: 0,
                        height: cam.height,
                        width: cam.width,
                        data: vec![],
                    },
                );
            }),
            vec!["expected RAW_RGB8, PNG or JPEG".into()],
        ),
        (
            act(&|o| {
                o.state = Some(Tensor {
                    dtype: DType::Float32 as i32,
                    shape: vec![1],
                    data: vec![0; 4],
                });
            }),
            vec![format!("expected [{}]", m.state_dim)],
        ),
        (
            act(&|o| {
                if let Some(s) = o.state.as_mut() {
                    s.dtype = DType::Int64 as i32;
                }
            }),
            vec!["dtype is INT64; expected FLOAT32".into()],
        ),
        (
            act(&|o| {
                if let Some(s) = o.state.as_mut() {
                    s.data[0..4].copy_from_slice(&f32::NAN.to_le_bytes());
                }
            }),
            vec!["observation.state[0] is NaN; expected a finite number".into()],
        ),
        (
            act(&|o| {
                o.state = None;
            }),
            vec!["observation.state is required".into()],
        ),
        (
            ActRequest {
                episode_id: String::new(),
                ..act(&|_| {})
            },
            vec!["episode_id".into()],
        ),
    ];
    for (req, needles) in cases {
        let needles: Vec<&str> = needles.iter().map(|s| s.as_str()).collect();
        expect(raw.act(req).await, Code::InvalidArgument, &needles);
    }
    // None of that touched the episode.
    assert_eq!(raw.act(act(&|_| {})).await.unwrap().into_inner().step, 0);

    // Oversized message: tonic's limit, reported as RESOURCE_EXHAUSTED.
    let huge = act(&|o| {
        o.images
            .insert(cam.name.clone(), raw_rgb8(1, 1, vec![0; 2 << 20]));
    });
    expect(
        raw.act(huge).await,
        Code::ResourceExhausted,
        &["too large", "limit"],
    );
    // The same over StreamAct, where the limit hits mid-stream.
    let huge = act(&|o| {
        o.images
            .insert(cam.name.clone(), raw_rgb8(1, 1, vec![0; 2 << 20]));
    });
    let mut answers = raw
        .stream_act(tokio_stream::iter(vec![huge]))
        .await
        .unwrap()
        .into_inner();
    expect(
        answers.message().await,
        Code::ResourceExhausted,
        &["too large"],
    );
    let text = server.metrics().await;
    assert_eq!(
        server_support::metric(
            &text,
            "hamlet_requests_total{code=\"RESOURCE_EXHAUSTED\",method=\"StreamAct\"}"
        ),
        1.0
    );
    assert_eq!(
        server_support::metric(
            &text,
            "hamlet_requests_total{code=\"RESOURCE_EXHAUSTED\",method=\"Act\"}"
        ),
        1.0
    );
    assert_eq!(
        server_support::metric(
            &text,
            "hamlet_requests_total{code=\"INVALID_ARGUMENT\",method=\"Act\"}"
        ),
        12.0
    );
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn not_found_says_unknown_ended_expired_or_evicted() {
    let mut o = opts();
    o.store.max_episodes = 2;
    o.store.ttl = Duration::from_millis(400);
    let server = TestServer::start(o).await;
    let mut c = server.client().await;
    let m = c.metadata().await.unwrap();
    let mut raw = c.raw();
    let act = |id: &str| ActRequest {
        episode_id: id.into(),
        step: 0,
        observation: Some(frame(&m, 0)),
    };

    expect(
        raw.act(act("nobody")).await,
        Code::NotFound,
        &["\"nobody\" is unknown"],
    );
    expect(
        raw.end_episode(EndEpisodeRequest {
            episode_id: "nobody".into(),
        })
        .await,
        Code::NotFound,
        &["unknown"],
    );

    let ep = c.start_episode_with_id(INSTR, "ended").await.unwrap();
    ep.end().await.unwrap();
    expect(
        raw.act(act("ended")).await,
        Code::NotFound,
        &["\"ended\" was ended"],
    );

    // ALREADY_EXISTS for a live id.
    c.start_episode_with_id(INSTR, "live").await.unwrap();
    expect(
        c.start_episode_with_id(INSTR, "live").await.map(|_| ()),
        Code::AlreadyExists,
        &["\"live\" is already live"],
    );

    // Capacity 2: "live" and "fresh" are live; "live" was used least recently, so "third" evicts it.
    tokio::time::sleep(Duration::from_millis(5)).await;
    c.start_episode_with_id(INSTR, "fresh").await.unwrap();
    c.start_episode_with_id(INSTR, "third").await.unwrap();
    expect(
        raw.act(act("live")).await,
        Code::NotFound,
        &["\"live\" was evicted", "capacity of 2"],
    );

    // TTL: "fresh" and "third" expire once idle for 400 ms.
    tokio::time::sleep(Duration::from_millis(700)).await;
    expect(
        raw.act(act("fresh")).await,
        Code::NotFound,
        &["\"fresh\" expired after 0.400s idle"],
    );
    expect(raw.act(act("third")).await, Code::NotFound, &["expired"]);

    let text = server.metrics().await;
    assert_eq!(
        server_support::metric(&text, "hamlet_episodes_ended_total{reason=\"ended\"}"),
        1.0
    );
    assert_eq!(
        server_support::metric(&text, "hamlet_episodes_ended_total{reason=\"evicted\"}"),
        1.0
    );
    assert_eq!(
        server_support::metric(&text, "hamlet_episodes_ended_total{reason=\"expired\"}"),
        2.0
    );
    assert_eq!(server_support::metric(&text, "hamlet_episodes_active"), 0.0);
    server.stop().await.unwrap();
}

/// A slow model keeps steps in flight: one computing, `queued` waiting.
async fn busy_server(queue_depth: usize, max_episodes: usize) -> TestServer {
    let p = policy();
    let mut o = opts();
    o.engine.queue_depth = queue_depth;
    o.engine.max_batch = 1;
    o.store.max_episodes = max_episodes;
    TestServer::start_with(p.clone(), Arc::new(Slow(p, Duration::from_millis(400))), o).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_full_queue_is_resource_exhausted() {
    let server = busy_server(1, 8).await;
    let mut c = server.client().await;
    let m = c.metadata().await.unwrap();
    for id in ["q0", "q1", "q2"] {
        c.start_episode_with_id(INSTR, id).await.unwrap();
    }
    let act = |id: &str| ActRequest {
        episode_id: id.into(),
        step: 0,
        observation: Some(frame(&m, 0)),
    };
    let (mut r0, mut r1, a0, a1) = (c.raw(), c.raw(), act("q0"), act("q1"));
    let first = tokio::spawn(async move { r0.act(a0).await });
    tokio::time::sleep(Duration::from_millis(100)).await; // q0 computing
    let second = tokio::spawn(async move { r1.act(a1).await });
    tokio::time::sleep(Duration::from_millis(100)).await; // q1 waiting in the queue
    let mut raw = c.raw();
    expect(
        raw.act(act("q2")).await,
        Code::ResourceExhausted,
        &["compute queue is full (1 steps waiting)"],
    );
    first.await.unwrap().unwrap();
    second.await.unwrap().unwrap();
    // The refused step left q2 as it was.
    assert!(!raw.act(act("q2")).await.unwrap().into_inner().replayed);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn capacity_without_an_idle_episode_is_resource_exhausted() {
    let server = busy_server(4, 2).await;
    let mut c = server.client().await;
    let m = c.metadata().await.unwrap();
    for id in ["b0", "b1"] {
        c.start_episode_with_id(INSTR, id).await.unwrap();
    }
    let act = |id: &str| ActRequest {
        episode_id: id.into(),
        step: 0,
        observation: Some(frame(&m, 0)),
    };
    let (mut r0, mut r1, a0, a1) = (c.raw(), c.raw(), act("b0"), act("b1"));
    let first = tokio::spawn(async move { r0.act(a0).await });
    let second = tokio::spawn(async move { r1.act(a1).await });
    tokio::time::sleep(Duration::from_millis(150)).await; // both in flight
    expect(
        c.start_episode_with_id(INSTR, "b2").await.map(|_| ()),
        Code::ResourceExhausted,
        &["capacity of 2 episodes", "step in flight"],
    );
    first.await.unwrap().unwrap();
    second.await.unwrap().unwrap();
    // Now both are idle: the least recently used one makes room.
    c.start_episode_with_id(INSTR, "b2").await.unwrap();
    server.stop().await.unwrap();
}
