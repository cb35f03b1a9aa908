//! Compiles the recording schema (`../../proto/foamflow/v1/*.proto`) with protox, the pure-Rust
//! protobuf compiler, so that no system `protoc` is needed: prost-build generates the Rust types
//! into OUT_DIR, and the FileDescriptorSet (every file, dependencies included, source info
//! stripped) is written there too, to be embedded as the schema data of the MCAP channels.
use prost::Message;
use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let root = manifest.join("../../proto");
    let dir = root.join("foamflow/v1");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .map(|entry| entry.expect("a directory entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "proto"))
        .collect();
    files.sort();
    println!("cargo:rerun-if-changed={}", dir.display());
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    let mut fds = protox::compile(&files, [&root]).unwrap_or_else(|e| panic!("proto/: {e:?}"));
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    prost_build::Config::new().compile_fds(fds.clone()).unwrap_or_else(|e| panic!("generating the proto types: {e}"));
    for file in &mut fds.file {
        file.source_code_info = None;
    }
    std::fs::write(out.join("foamflow_descriptors.bin"), fds.encode_to_vec()).expect("cannot write the descriptor set");
}
