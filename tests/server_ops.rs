//! Around the policy service: health, reflection, the metrics endpoint, graceful shutdown.

mod server_support;

use std::sync::Arc;
use std::time::{Duration, Instant};

use hamlet::client::actions;
use hamlet::proto::v1::ActRequest;
use server_support::{frame, instruction, metric, opts, policy, scrape, Slow, TestServer, INSTR};
use tokio_stream::StreamExt;
use tonic::transport::Channel;
use tonic::Code;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;
use tonic_health::pb::HealthCheckRequest;

// Measures hamlet_act_peak_memory_bytes, as the binary does.
#[global_allocator]
static ALLOC: hamlet::metrics::alloc::CountingAllocator = hamlet::metrics::alloc::CountingAllocator;

async fn health(ch: Channel, service: &str) -> Result<ServingStatus, tonic::Status> {
    let r = HealthClient::new(ch)
        .check(HealthCheckRequest {
            service: service.into(),
        })
        .await?;
    Ok(r.into_inner().status())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn health_is_serving_for_the_server_and_the_service() {
    let server = TestServer::start(opts()).await;
    let ch = Channel::from_shared(server.url())
        .unwrap()
        .connect()
        .await
        .unwrap();
    assert_eq!(
        health(ch.clone(), "").await.unwrap(),
        ServingStatus::Serving
    );
    assert_eq!(
        health(ch.clone(), "hamlet.v1.PolicyService").await.unwrap(),
        ServingStatus::Serving
    );
    assert_eq!(
        health(ch, "no.such.Service").await.unwrap_err().code(),
        Code::NotFound
    );
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn reflection_lists_the_service_v1_and_v1alpha() {
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
    use tonic_reflection::pb::v1::ServerReflectionRequest;
    use tonic_reflection::pb::v1alpha;

    let server = TestServer::start(opts()).await;
    let ch = Channel::from_shared(server.url())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let req = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut stream = ServerReflectionClient::new(ch.clone())
        .server_reflection_info(tokio_stream::iter(vec![req]))
        .await
        .unwrap()
        .into_inner();
    let resp = stream.next().await.unwrap().unwrap();
    let Some(MessageResponse::ListServicesResponse(list)) = resp.message_response else {
        panic!("{resp:?}")
    };
    let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
    assert!(
        names.contains(&"hamlet.v1.PolicyService".to_string()),
        "{names:?}"
    );
    assert!(
        names.contains(&"grpc.health.v1.Health".to_string()),
        "{names:?}"
    );

    // The service's file, by symbol.
    let req = ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::FileContainingSymbol(
            "hamlet.v1.PolicyService".into(),
        )),
    };
    let mut stream = ServerReflectionClient::new(ch.clone())
        .server_reflection_info(tokio_stream::iter(vec![req]))
        .await
        .unwrap()
        .into_inner();
    let resp = stream.next().await.unwrap().unwrap();
    assert!(
        matches!(resp.message_response, Some(MessageResponse::FileDescriptorResponse(f)) if !f.file_descriptor_proto.is_empty())
    );

    let req = v1alpha::ServerReflectionRequest {
        host: String::new(),
        message_request: Some(
            v1alpha::server_reflection_request::MessageRequest::ListServices(String::new()),
        ),
    };
    let mut stream = v1alpha::server_reflection_client::ServerReflectionClient::new(ch)
        .server_reflection_info(tokio_stream::iter(vec![req]))
        .await
        .unwrap()
        .into_inner();
    let resp = stream.next().await.unwrap().unwrap();
    let Some(v1alpha::server_reflection_response::MessageResponse::ListServicesResponse(list)) =
        resp.message_response
    else {
        panic!("{resp:?}")
    };
    assert!(list
        .service
        .iter()
        .any(|s| s.name == "hamlet.v1.PolicyService"));
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn metrics_count_the_requests_made() {
    let server = TestServer::start(opts()).await;
    let before = server.metrics().await;
    for name in [
        "hamlet_act_duration_seconds",
        "hamlet_act_peak_memory_bytes",
        "hamlet_requests_total",
        "hamlet_episodes_active",
        "hamlet_episodes_ended_total",
        "hamlet_episode_memory_bytes",
        "hamlet_batch_size",
        "hamlet_model_info",
    ] {
        assert!(
            before.contains(&format!("# HELP {name} ")),
            "{name} not described at start-up"
        );
    }
    let p = policy();
    assert!(
        before.contains(&format!("model_name=\"{}\"", p.config().model_name)),
        "{before}"
    );
    assert!(before.contains(&format!("memory_mode=\"{}\"", p.memory_mode().as_str())));
    assert!(before.contains(&format!("history_length=\"{}\"", p.history_length())));

    let mut c = server.client().await;
    let m = c.metadata().await.unwrap();
    let mut a = c.start_episode(INSTR).await.unwrap();
    let b = c.start_episode(&instruction(1)).await.unwrap();
    for t in 0..5 {
        a.act(frame(&m, t)).await.unwrap();
    }
    let mut raw = c.raw();
    // One replay (OK), one conflict (FAILED_PRECONDITION), one bad observation (INVALID_ARGUMENT).
    raw.act(ActRequest {
        episode_id: a.id().into(),
        step: 4,
        observation: Some(frame(&m, 4)),
    })
    .await
    .unwrap();
    raw.act(ActRequest {
        episode_id: a.id().into(),
        step: 4,
        observation: Some(frame(&m, 9)),
    })
    .await
    .unwrap_err();
    raw.act(ActRequest {
        episode_id: a.id().into(),
        step: 5,
        observation: None,
    })
    .await
    .unwrap_err();
    {
        let mut b = b.clone();
        let mut s = b.stream().await.unwrap();
        for t in 0..3 {
            assert!(actions(&s.act(frame(&m, t)).await.unwrap()).is_some());
        }
    }
    b.end().await.unwrap();

    let text = server.metrics().await;
    let req = |method: &str, code: &str| {
        metric(
            &text,
            &format!("hamlet_requests_total{{code=\"{code}\",method=\"{method}\"}}"),
        )
    };
    assert_eq!(req("GetMetadata", "OK"), 1.0, "{text}");
    assert_eq!(req("StartEpisode", "OK"), 2.0);
    assert_eq!(req("Act", "OK"), 6.0);
    assert_eq!(req("Act", "FAILED_PRECONDITION"), 1.0);
    assert_eq!(req("Act", "INVALID_ARGUMENT"), 1.0);
    assert_eq!(req("StreamAct", "OK"), 3.0);
    assert_eq!(req("EndEpisode", "OK"), 1.0);
    // 5 unary + 3 streamed steps computed; the replay is not a step.
    assert_eq!(
        metric(&text, "hamlet_act_duration_seconds_count{stage=\"total\"}"),
        8.0
    );
    assert_eq!(
        metric(
            &text,
            "hamlet_act_duration_seconds_count{stage=\"backbone\"}"
        ),
        8.0
    );
    assert_eq!(metric(&text, "hamlet_batch_size_sum"), 8.0);
    assert_eq!(metric(&text, "hamlet_episodes_active"), 1.0);
    assert_eq!(
        metric(&text, "hamlet_episodes_ended_total{reason=\"ended\"}"),
        1.0
    );
    assert!(metric(&text, "hamlet_episode_memory_bytes") > 0.0);
    assert!(
        metric(&text, "hamlet_act_peak_memory_bytes_count") >= 1.0,
        "{text}"
    );
    assert!(metric(&text, "hamlet_act_peak_memory_bytes_sum") > 0.0);
    assert!(scrape(server.metrics_addr, "/nope").await.contains("404"));
    a.end().await.unwrap();
    let text = server.metrics().await;
    assert_eq!(metric(&text, "hamlet_episode_memory_bytes"), 0.0);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn shutdown_finishes_the_call_in_flight_and_refuses_new_ones() {
    let p = policy();
    let mut o = opts();
    o.shutdown_grace = Duration::from_secs(5);
    let mut server =
        TestServer::start_with(p.clone(), Arc::new(Slow(p, Duration::from_millis(600))), o).await;
    let mut c = server.client().await;
    let m = c.metadata().await.unwrap();
    let ch = Channel::from_shared(server.url())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut ep = c.start_episode(INSTR).await.unwrap();
    let other = c.start_episode(INSTR).await.unwrap();
    let obs = frame(&m, 0);
    let in_flight = tokio::spawn(async move { ep.act(obs).await });
    tokio::time::sleep(Duration::from_millis(150)).await;

    let t0 = Instant::now();
    server.signal();
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert_eq!(
        health(ch.clone(), "").await.unwrap(),
        ServingStatus::NotServing
    );
    assert_eq!(
        health(ch.clone(), "hamlet.v1.PolicyService").await.unwrap(),
        ServingStatus::NotServing
    );
    let e = c
        .raw()
        .act(ActRequest {
            episode_id: other.id().into(),
            step: 0,
            observation: Some(frame(&m, 0)),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), Code::Unavailable, "{}", e.message());
    assert!(e.message().contains("draining"), "{}", e.message());
    // The client's retry gives up after its attempts on a draining server.
    let e = other.clone().act(frame(&m, 0)).await.unwrap_err();
    assert_eq!(e.code(), Code::Unavailable);

    let answer = in_flight
        .await
        .unwrap()
        .expect("the call in flight is answered");
    assert_eq!(answer.step, 0);
    server.join().await.expect("run_server returns Ok");
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "shutdown took {:?}",
        t0.elapsed()
    );
    let _ = other.next_step();
}
