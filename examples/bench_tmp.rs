//! Temporary: drives `hamlet bench` until the lead wires it into the CLI. Deleted before hand-off.
use clap::Parser;

#[global_allocator]
static ALLOCATOR: hamlet::metrics::alloc::CountingAllocator = hamlet::metrics::alloc::CountingAllocator;

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    cmd: hamlet::bench::BenchCommand,
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt().with_writer(std::io::stderr).init();
    hamlet::bench::run(Cli::parse().cmd)
}
