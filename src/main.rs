//! The `hamlet` binary: parses the command line and hands it to [`hamlet::cli`].

use std::io::IsTerminal;

use clap::Parser;

/// Counts every allocation so each step can report its peak memory (`hamlet_act_peak_memory_bytes`).
#[global_allocator]
static ALLOCATOR: hamlet::metrics::alloc::CountingAllocator =
    hamlet::metrics::alloc::CountingAllocator;

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        // Colour codes only on a terminal, so logs collected from a file or journald stay clean.
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    match hamlet::cli::run(hamlet::cli::Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
