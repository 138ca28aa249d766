//! Every error of the serving path becomes a gRPC status here, in one place, so that the codes
//! of the contract (DESIGN §3) can be checked against a single `match`.

use std::convert::Infallible;
use std::sync::Arc;
use std::task::{Context, Poll};

use tonic::body::Body;
use tonic::codegen::http;
use tonic::server::NamedService;
use tonic::{Code, Status};

use super::ServiceError;
use crate::engine::EngineError;
use crate::metrics::{Metrics, METHODS};
use crate::model::policy::PolicyError;
use crate::session::store::StoreError;

impl From<ServiceError> for Status {
    fn from(e: ServiceError) -> Status {
        let message = e.to_string();
        let code = match &e {
            ServiceError::Validation(_) => Code::InvalidArgument,
            ServiceError::Tokenizer(_) => Code::InvalidArgument,
            ServiceError::Store(s) => match s {
                StoreError::Unknown { .. }
                | StoreError::Ended { .. }
                | StoreError::Expired { .. }
                | StoreError::Evicted { .. } => Code::NotFound,
                StoreError::AlreadyExists { .. } => Code::AlreadyExists,
                StoreError::AtCapacity { .. } => Code::ResourceExhausted,
                StoreError::StepConflict { .. } | StoreError::StepOutOfOrder { .. } => {
                    Code::FailedPrecondition
                }
            },
            ServiceError::Engine(en) => match en {
                EngineError::QueueFull { .. } => Code::ResourceExhausted,
                EngineError::Stopped => Code::Unavailable,
                EngineError::Policy(p) => match p {
                    // Validation should have caught these; the message still names the input.
                    PolicyError::Input { .. } | PolicyError::Tokenizer(_) => Code::InvalidArgument,
                    PolicyError::Model(_) | PolicyError::BatchMismatch { .. } => Code::Internal,
                },
                EngineError::Panicked(_) => Code::Internal,
            },
            ServiceError::Draining => Code::Unavailable,
            ServiceError::MessageTooLarge(_) => Code::ResourceExhausted,
            ServiceError::Internal(_) => Code::Internal,
        };
        Status::new(code, message)
    }
}

/// tonic's message-size limit answers `OUT_OF_RANGE` ("decoded message length too large");
/// the contract and gRPC's own convention say `RESOURCE_EXHAUSTED`.
pub fn remap_decode_status(status: Status) -> Status {
    if status.code() == Code::OutOfRange && status.message().contains("message length too large") {
        Status::from(ServiceError::MessageTooLarge(format!(
            "{} (raise --max-message-bytes on the server or send smaller images, e.g. PNG/JPEG)",
            status.message()
        )))
    } else {
        status
    }
}

/// Wraps a generated gRPC server so that unary calls rejected by tonic's decoding-size limit
/// (answered before any handler runs) carry `RESOURCE_EXHAUSTED` like every other limit, and
/// are counted in `hamlet_requests_total` like every other answer.
#[derive(Clone)]
pub struct OversizeAsResourceExhausted<S> {
    inner: S,
    metrics: Arc<Metrics>,
}

impl<S> OversizeAsResourceExhausted<S> {
    pub fn new(inner: S, metrics: Arc<Metrics>) -> Self {
        OversizeAsResourceExhausted { inner, metrics }
    }
}

impl<S: NamedService> NamedService for OversizeAsResourceExhausted<S> {
    const NAME: &'static str = S::NAME;
}

impl<S> tonic::codegen::Service<http::Request<Body>> for OversizeAsResourceExhausted<S>
where
    S: tonic::codegen::Service<
        http::Request<Body>,
        Response = http::Response<Body>,
        Error = Infallible,
    >,
    S::Future: Send + 'static,
{
    type Response = http::Response<Body>;
    type Error = Infallible;
    type Future = tonic::codegen::BoxFuture<Self::Response, Infallible>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Infallible>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, req: http::Request<Body>) -> Self::Future {
        // "/hamlet.v1.PolicyService/Act" -> "Act"
        let method = req
            .uri()
            .path()
            .rsplit('/')
            .next()
            .unwrap_or_default()
            .to_string();
        let metrics = self.metrics.clone();
        let fut = self.inner.call(req);
        Box::pin(async move {
            let mut resp = fut.await?;
            // Only trailers-only responses carry the status in the headers; that is how tonic
            // answers a request it could not decode.
            if let Some(status) = Status::from_header_map(resp.headers()) {
                if status.code() == Code::OutOfRange {
                    let remapped = remap_decode_status(status);
                    if remapped.code() != Code::OutOfRange {
                        if let Some(known) = METHODS.iter().find(|m| **m == method) {
                            metrics.count_request(known, remapped.code());
                        }
                        let headers = resp.headers_mut();
                        headers.remove("grpc-message");
                        headers.remove("grpc-status-details-bin");
                        if let Err(e) = remapped.add_header(headers) {
                            tracing::warn!(error = %e, "could not rewrite an oversize status");
                        }
                    }
                }
            }
            Ok(resp)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::service::validation::ValidationError;

    #[test]
    fn codes_follow_the_contract() {
        let cases: Vec<(ServiceError, Code)> = vec![
            (
                ValidationError::EmptyInstruction.into(),
                Code::InvalidArgument,
            ),
            (
                ServiceError::Tokenizer("unknown word".into()),
                Code::InvalidArgument,
            ),
            (
                StoreError::Unknown { id: "a".into() }.into(),
                Code::NotFound,
            ),
            (StoreError::Ended { id: "a".into() }.into(), Code::NotFound),
            (
                StoreError::Expired {
                    id: "a".into(),
                    ttl_secs: 1.0,
                }
                .into(),
                Code::NotFound,
            ),
            (
                StoreError::Evicted {
                    id: "a".into(),
                    max: 2,
                }
                .into(),
                Code::NotFound,
            ),
            (
                StoreError::AlreadyExists { id: "a".into() }.into(),
                Code::AlreadyExists,
            ),
            (
                StoreError::AtCapacity { max: 2 }.into(),
                Code::ResourceExhausted,
            ),
            (
                StoreError::StepConflict {
                    id: "a".into(),
                    step: 1,
                    expected: 2,
                }
                .into(),
                Code::FailedPrecondition,
            ),
            (
                StoreError::StepOutOfOrder {
                    id: "a".into(),
                    got: 5,
                    expected: 2,
                    retry: String::new(),
                }
                .into(),
                Code::FailedPrecondition,
            ),
            (
                EngineError::QueueFull { depth: 4 }.into(),
                Code::ResourceExhausted,
            ),
            (EngineError::Stopped.into(), Code::Unavailable),
            (EngineError::Panicked("x".into()).into(), Code::Internal),
            (ServiceError::Draining, Code::Unavailable),
            (
                ServiceError::MessageTooLarge("x".into()),
                Code::ResourceExhausted,
            ),
            (ServiceError::Internal("x".into()), Code::Internal),
        ];
        for (e, code) in cases {
            let text = e.to_string();
            let s = Status::from(e);
            assert_eq!(s.code(), code, "{text}");
            assert_eq!(s.message(), text);
        }
        let s = remap_decode_status(Status::out_of_range(
            "Error, decoded message length too large: found 10 bytes, the limit is: 5 bytes",
        ));
        assert_eq!(s.code(), Code::ResourceExhausted);
        assert!(s.message().contains("the limit is: 5 bytes"));
    }
}
