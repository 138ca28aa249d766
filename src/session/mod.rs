//! Episodes: the per-episode history FIFO ([`history`]) and the concurrent episode store.

pub mod history;
pub mod store;

pub use history::EpisodeMemory;
