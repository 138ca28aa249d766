//! # HAMLET policy server
//!
//! Turns a Vision-Language-Action policy into a history-aware one (HAMLET, ICLR 2026) and serves
//! it over gRPC. Where a request goes:
//!
//! 1. [`service`] — the gRPC face (`hamlet.v1.PolicyService`): validates and decodes a request
//!    ([`service::validation`]), maps every error to a status code in one place.
//! 2. [`session`] — the episode store: per robot episode, its step counter, last answer (for
//!    exactly-once retries) and [`session::EpisodeMemory`], the FIFO of moment-token outputs.
//! 3. [`engine`] — a bounded queue in front of dedicated compute threads, off the async runtime.
//! 4. [`model`] — the policy in candle: vision encoder, language model with moment tokens,
//!    memory module, flow-matching action head; [`model::Policy::step`] runs one step for a batch
//!    of episodes with their memories passed in from outside.
//! 5. [`metrics`] — Prometheus metrics, the same quantities as the paper's efficiency table.
//!
//! Around them: [`cli`] (the `hamlet` binary), [`client`] (a Rust client for robot
//! controllers and tests), [`train`] (training stages), [`bench`] (benchmarks).

pub mod proto {
    //! Generated code for the public contract, `proto/hamlet/v1/policy.proto`.
    pub mod v1 {
        tonic::include_proto!("hamlet.v1");
    }
    /// Encoded file descriptor set, for gRPC server reflection.
    pub const FILE_DESCRIPTOR_SET: &[u8] =
        tonic::include_file_descriptor_set!("hamlet_v1_descriptor");
}

pub mod bench;
pub mod cli;
pub mod client;
pub mod data;
pub mod engine;
pub mod metrics;
pub mod model;
pub mod service;
pub mod session;
pub mod train;
