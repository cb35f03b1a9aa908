//! `foamreplay shot`: a screenshot of the viewer at one iteration, without a display. The run up
//! to that iteration (its series, and its frame there) is saved as a temporary `.rrd`, which a
//! headless rerun viewer (`rerun --headless FILE --screenshot-to PNG`) loads and shoots. The
//! viewer's log is kept to errors (`RUST_LOG=error`) so that its start-up notices (software
//! rasteriser, gRPC port, loading) are not drawn over the plots.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

use crate::colouring::ColourBy;
use crate::layers::Layer;
use crate::series::McapFile;
use crate::view::{self, Options, Sent, Target};

/// How long the headless viewer may take, seconds.
pub const TIMEOUT_SECONDS: u64 = 120;

/// Writes the PNG bytes of the screenshot of `file` at `iteration` (default: the last) in a
/// `width x height` window, as `look` asks; `scratch` is a directory for the temporary files.
/// What a shot shows: the bubbles' colouring and the field layers drawn over them.
pub struct Look {
    pub colour_by: ColourBy,
    pub layers: Vec<Layer>,
}

pub fn shot(
    file: &McapFile,
    iteration: Option<u32>,
    size: (u32, u32),
    look: Look,
    scratch: &Path,
) -> Result<(Vec<u8>, Sent)> {
    let rrd = scratch.join(format!("foamreplay-shot-{}.rrd", std::process::id()));
    let png = scratch.join(format!("foamreplay-shot-{}.png", std::process::id()));
    let result = (|| {
        let sent = view::view(
            file,
            &Options {
                target: Target::Save(rrd.clone()),
                frame_step: 1,
                until: iteration,
                last_frame_only: true,
                colour_by: look.colour_by,
                layers: look.layers,
            },
        )?;
        if sent.frames == 0 {
            bail!("{}: no frame at or before iteration {} could be read", file.path.display(), iteration.unwrap_or(0));
        }
        let mut child = Command::new("rerun")
            .arg("--headless")
            .arg(&rrd)
            .args(["--window-size", &format!("{}x{}", size.0, size.1), "--screenshot-to"])
            .arg(&png)
            .env("RUST_LOG", "error")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .context("cannot start `rerun` (is it on the PATH? pip install rerun-sdk==0.36.3)")?;
        let start = Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait()? {
                break status;
            }
            if start.elapsed() > Duration::from_secs(TIMEOUT_SECONDS) {
                let _ = child.kill();
                let _ = child.wait();
                bail!("the headless viewer took more than {TIMEOUT_SECONDS} s: no screenshot");
            }
            std::thread::sleep(Duration::from_millis(100));
        };
        let mut stderr = String::new();
        if let Some(mut e) = child.stderr.take() {
            use std::io::Read as _;
            let _ = e.read_to_string(&mut stderr);
        }
        if !status.success() || !png.exists() {
            bail!(
                "the headless viewer wrote no screenshot ({status}); it needs a Vulkan driver (Debian: mesa-vulkan-drivers): {}",
                stderr.lines().rev().take(3).collect::<Vec<_>>().join(" | ")
            );
        }
        let bytes = std::fs::read(&png).with_context(|| format!("cannot read {}", png.display()))?;
        Ok((bytes, sent))
    })();
    let _ = std::fs::remove_file(&rrd);
    let _ = std::fs::remove_file(&png);
    result
}

/// `WIDTHxHEIGHT`, each 100 to 8000 pixels.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once('x').ok_or_else(|| format!("{s:?} is not WIDTHxHEIGHT (for example 1280x800)"))?;
    let parse = |v: &str| v.trim().parse::<u32>().ok().filter(|v| (100..=8000).contains(v));
    match (parse(w), parse(h)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err(format!("{s:?}: width and height must be whole numbers from 100 to 8000")),
    }
}
