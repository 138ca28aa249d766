//! `cargo bench`: the efficiency table (single-frame, multi-frame, HAMLET at history 4 and 8)
//! and one policy step at batch 1 and 8, on the built-in model — the same measurements as
//! `hamlet bench efficiency` and `hamlet bench step`, with the counting allocator installed so
//! peak memory is reported. Pass flags after `--`, e.g. `cargo bench -- --steps 300`.

use clap::Parser;

#[global_allocator]
static ALLOCATOR: hamlet::metrics::alloc::CountingAllocator =
    hamlet::metrics::alloc::CountingAllocator;

#[derive(Parser)]
struct Args {
    /// Measured steps per configuration.
    #[arg(long, default_value_t = 100)]
    steps: usize,
    /// Accepted and ignored: cargo passes `--bench` to every bench target.
    #[arg(long, hide = true)]
    bench: bool,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let steps = args.steps.to_string();
    for argv in [
        vec!["hamlet", "bench", "efficiency", "--steps", &steps],
        vec!["hamlet", "bench", "step", "--steps", &steps],
    ] {
        hamlet::cli::run(hamlet::cli::Cli::parse_from(argv))?;
    }
    Ok(())
}
