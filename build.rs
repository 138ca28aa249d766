//! Compiles `proto/hamlet/v1/policy.proto` with a vendored `protoc` (the build machines have
//! none) and writes a file descriptor set so the server can offer gRPC reflection.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let protoc = protoc_bin_vendored::protoc_bin_path()?;
    // SAFETY: build scripts are single-threaded; nothing else reads the environment here.
    unsafe { std::env::set_var("PROTOC", protoc) };
    let out_dir = PathBuf::from(std::env::var("OUT_DIR")?);
    println!("cargo:rerun-if-changed=proto/hamlet/v1/policy.proto");
    tonic_prost_build::configure()
        .file_descriptor_set_path(out_dir.join("hamlet_v1_descriptor.bin"))
        .compile_protos(&["proto/hamlet/v1/policy.proto"], &["proto"])?;
    Ok(())
}
