//! Real recordings for the end-to-end tests: the small scene recorded once per test process by
//! the `foamflow` binary of this build, and the checks the figure tests share.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use serde_json::Value;

use super::*;

pub struct Recorded {
    pub mcap: PathBuf,
    /// `foamflow run --json`'s report.
    pub report: Value,
}

/// Records `scene` (text) with foamflow once per test process.
pub fn record(name: &str, scene: &str) -> Option<Recorded> {
    let bin = foamflow_bin();
    if !require("the foamflow binary (built by cargo test --workspace, or FOAMFLOW_BIN)", bin.is_some()) {
        return None;
    }
    let bin = bin.unwrap();
    let dir = scratch("real");
    let toml = dir.join(format!("{name}.toml"));
    std::fs::write(&toml, scene).unwrap();
    let mcap = dir.join(format!("{name}.mcap"));
    let out = Command::new(&bin)
        // `--check`: the recording passes `foamflow check` before anything replays it.
        .args(["run", toml.to_str().unwrap(), "-o", mcap.to_str().unwrap(), "--force", "--json", "--quiet", "--check"])
        .output()
        .unwrap();
    let (stdout, stderr) = text(&out);
    let recorded = out.status.success() && mcap.exists();
    if !require(&format!("a foamflow that records (`foamflow run -o`): {}", stderr.trim()), recorded) {
        return None;
    }
    let report =
        serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("foamflow's --json is not JSON ({e}): {stdout}"));
    Some(Recorded { mcap, report })
}

pub fn small_scene() -> String {
    std::fs::read_to_string(repo_root().join("scenes/small-flow.toml")).unwrap()
}

pub fn small() -> Option<&'static Recorded> {
    static SMALL: OnceLock<Option<Recorded>> = OnceLock::new();
    SMALL.get_or_init(|| record("small-flow", &small_scene())).as_ref()
}

pub fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) + 1e-300
}

pub fn decode_png(path: &Path) -> (usize, usize, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let px = buf[..info.buffer_size()].chunks(channels).map(|c| [c[0], c[1], c[2]]).collect();
    (info.width as usize, info.height as usize, px)
}

pub fn python_ready() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import mcap, mcap_protobuf, matplotlib, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    require("python3 with tools/analysis/requirements.txt", ok)
}
