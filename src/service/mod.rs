//! The gRPC face of the server: `hamlet.v1.PolicyService` ([`grpc`]), request validation and
//! decoding ([`validation`]), the one mapping from errors to status codes ([`conversions`]), and
//! the process around them: flags, listeners, health, reflection, metrics endpoint and graceful
//! shutdown ([`server`]).

pub mod conversions;
pub mod grpc;
pub mod server;
pub mod validation;

pub use grpc::PolicyServiceImpl;
pub use server::{run_server, run_server_with, serve, ServeArgs, ServerOptions};

use crate::engine::EngineError;
use crate::session::store::StoreError;
use validation::ValidationError;

/// Everything a call can fail with. [`conversions`] maps each variant to a gRPC code.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    #[error(transparent)]
    Validation(#[from] ValidationError),
    /// The tokenizer refused the instruction (e.g. unknown words in a closed vocabulary).
    #[error("instruction: {0}")]
    Tokenizer(String),
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Engine(#[from] EngineError),
    #[error("the server is draining for shutdown; retry on another replica or after restart")]
    Draining,
    /// A request above `--max-message-bytes` (tonic rejects it before decoding).
    #[error("request message is too large: {0}")]
    MessageTooLarge(String),
    /// A bug on the server side, e.g. the model returned the wrong number of actions.
    #[error("internal error: {0}")]
    Internal(String),
}
