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

/// How many times a shot is taken before giving up on the recording loading in time.
const ATTEMPTS: usize = 3;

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
        // The viewer shoots ten frames after it starts, loaded or not; on a busy machine the
        // recording may not be in by then. A shot without the foam is taken again.
        for _ in 0..ATTEMPTS {
            let bytes = shoot(&rrd, &png, size)?;
            if shows_the_foam(&bytes) {
                return Ok((bytes, sent));
            }
        }
        bail!(
            "the headless viewer shot {ATTEMPTS} times before {} had loaded (no foam in the view); \
             try again on a less busy machine",
            file.path.display()
        )
    })();
    let _ = std::fs::remove_file(&rrd);
    let _ = std::fs::remove_file(&png);
    result
}

/// One headless viewer run on `rrd`: the PNG bytes it wrote to `png`.
fn shoot(rrd: &Path, png: &Path, size: (u32, u32)) -> Result<Vec<u8>> {
    let _ = std::fs::remove_file(png);
    let mut child = Command::new("rerun")
        // A viewer of its own on a free port: on rerun's default port, a viewer already running
        // there would be handed the file instead, and no screenshot taken.
        .args(["--headless", "--new"])
        .arg(rrd)
        .args(["--window-size", &format!("{}x{}", size.0, size.1), "--screenshot-to"])
        .arg(png)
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
    std::fs::read(png).with_context(|| format!("cannot read {}", png.display()))
}

/// Whether a screenshot shows the foam: the foam view (the left three fifths of the window) has
/// a white background, and a loaded one has films drawn on it. Rows more than a quarter white
/// bound the view (above and below the channel the background shows whatever the colouring);
/// in that box at least 0.5 % of the pixels must be dark (two walls of 3 pixels in 800 rows would
/// be about 0.7 %; the default run's shots measure 6 to 8 %). A view whose recording has not
/// loaded is white and empty, and the viewer's own screens are dark: neither passes. A PNG that
/// cannot be decoded does not either.
pub fn shows_the_foam(png_bytes: &[u8]) -> bool {
    let Ok(mut reader) = png::Decoder::new(std::io::Cursor::new(png_bytes)).read_info() else {
        return false;
    };
    let Some(size) = reader.output_buffer_size() else { return false };
    let mut buf = vec![0; size];
    let Ok(info) = reader.next_frame(&mut buf) else { return false };
    if info.bit_depth != png::BitDepth::Eight || info.color_type.samples() < 3 {
        return false;
    }
    let (w, h, n) = (info.width as usize, info.height as usize, info.color_type.samples());
    let px = |x: usize, y: usize| &buf[y * info.line_size + x * n..][..3];
    let view_w = w * 3 / 5;
    let white_rows: Vec<usize> =
        (0..h).filter(|&y| (0..view_w).filter(|&x| px(x, y).iter().all(|&c| c > 240)).count() > view_w / 4).collect();
    let (Some(&y0), Some(&y1)) = (white_rows.first(), white_rows.last()) else { return false };
    if y1 - y0 < h / 4 {
        return false;
    }
    let dark =
        (y0..=y1).flat_map(|y| (0..view_w).map(move |x| (x, y))).filter(|&(x, y)| px(x, y).iter().all(|&c| c < 70));
    dark.count() * 200 >= view_w * (y1 - y0 + 1)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A 400x250 window: dark UI, a white foam view below a 20-pixel bar in the left three
    /// fifths, and `lines` dark horizontal lines (films) across the view.
    fn window(lines: usize) -> Vec<u8> {
        let (w, h) = (400usize, 250usize);
        let mut rgb = vec![30u8; w * h * 3];
        for y in 20..h {
            for x in 0..w * 3 / 5 {
                let film = lines > 0 && (y - 20) % ((h - 20) / lines) == 0;
                rgb[(y * w + x) * 3..][..3].fill(if film { 0 } else { 255 });
            }
        }
        crate::raster::png_bytes(w as u32, h as u32, &rgb).unwrap()
    }

    #[test]
    fn a_view_with_films_shows_the_foam_and_an_empty_or_dark_one_does_not() {
        assert!(shows_the_foam(&window(23)), "23 film lines: 10 % of the view dark");
        assert!(!shows_the_foam(&window(0)), "a white view without films: not loaded");
        assert!(!shows_the_foam(&crate::raster::png_bytes(400, 250, &vec![30; 400 * 250 * 3]).unwrap()), "all dark");
        assert!(!shows_the_foam(b"not a png"));
    }
}
