//! `foamreplay stats --json`'s histograms and `stats --plots DIR`'s PNGs on a synthetic
//! recording whose counts are known by hand: four bubbles of known pressures, frames alternating
//! between a hexagonal patch (all six-sided) and one with a 5-7 dislocation, the T1 events
//! written (one avalanche fewer than `/solver` counts).

mod common;

use std::path::{Path, PathBuf};

use common::*;
use foamproto::v1::*;
use serde_json::Value;

const ITERATIONS: u32 = 100;
const TRANSIENT: u32 = 40;

/// The synthetic run with every frame's bubbles replaced: pressures 1.0, 1.13, 1.37, 1.5 (so
/// p - <p> = -0.25, -0.12, 0.12, 0.25: bins 0, 10, 29 and 39 of 40 over [-0.25, 0.25]), sides
/// 6, 6, 6, 6 on even iterations and 5, 6, 6, 7 on odd ones.
fn recording(name: &str) -> (Synthetic, PathBuf) {
    let mut s = synthetic(ITERATIONS, TRANSIENT, 1);
    for f in &mut s.frames {
        f.bubbles = Some(Bubbles {
            area: vec![0.25; 4],
            pressure: vec![1.0, 1.13, 1.37, 1.5],
            centroid_x: vec![0.125, 0.375, 0.625, 0.875],
            centroid_y: vec![0.5; 4],
            sides: if f.iteration % 2 == 0 { vec![6, 6, 6, 6] } else { vec![5, 6, 6, 7] },
        });
    }
    // One avalanche of the window left out of /events (its T1s stay in /solver's counts), so
    // that counts from /solver would differ from those of the events written.
    let k = s.events.iter().position(|m| m.iteration > TRANSIENT).expect("an avalanche after the transient");
    s.events.remove(k);
    let path = scratch(name).join("run.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    (s, path)
}

fn stats(path: &Path, args: &[&str]) -> std::process::Output {
    foamreplay().arg("stats").arg(path).args(args).output().unwrap()
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|x| x.as_f64().unwrap()).collect()
}

/// T1 events per iteration as written.
fn t1_written(s: &Synthetic) -> Vec<(u32, u64)> {
    s.events
        .iter()
        .map(|m| (m.iteration, m.events.iter().filter(|e| e.kind == EventKind::T1 as i32).count() as u64))
        .filter(|&(_, n)| n > 0)
        .collect()
}

#[test]
fn histogram_counts_equal_the_hand_computation() {
    let (s, path) = recording("histograms");
    let out = stats(&path, &["--json"]);
    assert!(out.status.success(), "{}", text(&out).1);
    let r: Value = serde_json::from_str(&text(&out).0).unwrap();
    let h = &r["histograms"];
    let frames = (ITERATIONS - TRANSIENT) as u64; // iterations 41..=100, a frame each
    assert_eq!(r["averaged_iterations"], serde_json::json!([TRANSIENT + 1, ITERATIONS]));
    assert_eq!(h["frames"].as_u64(), Some(frames));

    let p = &h["bubble_pressure"];
    assert_eq!(p["unit"], "gamma/L");
    assert_eq!(p["samples"].as_u64(), Some(4 * frames));
    let edges = numbers(&p["bin_edges"]);
    assert_eq!(edges.len(), 41);
    assert!((edges[0] + 0.25).abs() < 1e-12 && (edges[40] - 0.25).abs() < 1e-12, "{edges:?}");
    let counts = numbers(&p["counts"]);
    assert_eq!(counts.iter().sum::<f64>(), (4 * frames) as f64);
    for (k, &c) in counts.iter().enumerate() {
        let expected = if [0, 10, 29, 39].contains(&k) { frames } else { 0 };
        assert_eq!(c, expected as f64, "pressure bin {k}: {counts:?}");
    }

    let sides = &h["side_number"];
    assert_eq!(numbers(&sides["values"]), [5.0, 6.0, 7.0]);
    assert_eq!(numbers(&sides["bin_edges"]), [4.5, 5.5, 6.5, 7.5]);
    // 30 odd iterations (41, 43, ..., 99) with one 5 and one 7, 30 even ones all six-sided.
    let (odd, even) = (30.0, 30.0);
    assert_eq!(numbers(&sides["counts"]), [odd, 2.0 * odd + 4.0 * even, odd]);
    assert_eq!(sides["samples"].as_u64(), Some(4 * frames));

    let written = t1_written(&s);
    let in_window: Vec<u64> =
        written.iter().filter(|(it, _)| (TRANSIENT + 1..=ITERATIONS).contains(it)).map(|&(_, n)| n).collect();
    assert!(in_window.len() >= 3, "the generator writes avalanches now and then: {written:?}");
    let a = &h["avalanche_size"];
    let values = numbers(&a["values"]);
    let largest = *in_window.iter().max().unwrap();
    let smallest = *in_window.iter().min().unwrap();
    assert_eq!(values, (smallest..=largest).map(|v| v as f64).collect::<Vec<_>>());
    for (v, c) in values.iter().zip(numbers(&a["counts"])) {
        assert_eq!(c, in_window.iter().filter(|&&n| n as f64 == *v).count() as f64, "size {v}");
    }
    assert_eq!(a["samples"].as_u64(), Some(in_window.len() as u64));

    // Blocks of 2 iterations (100 iterations, at most 60 blocks): 1-2, 3-4, ..., 99-100.
    let rate = &h["t1_rate"];
    let edges = numbers(&rate["iteration_edges"]);
    assert_eq!(edges, (0..=50).map(|k| 2.0 * k as f64).collect::<Vec<_>>());
    let t1 = numbers(&rate["t1"]);
    let r_ = numbers(&rate["rate"]);
    for k in 0..50 {
        let n: u64 = written.iter().filter(|(it, _)| (2 * k + 1..=2 * k + 2).contains(it)).map(|&(_, n)| n).sum();
        assert_eq!(t1[k as usize], n as f64, "block {k}");
        assert_eq!(r_[k as usize], n as f64 / 2.0, "block {k}");
    }
    assert_eq!(rate["transient"].as_u64(), Some(TRANSIENT as u64));
}

fn decode_png(path: &Path) -> (usize, usize, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let px = buf[..info.buffer_size()].chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    (info.width as usize, info.height as usize, px)
}

const PNGS: [&str; 4] = ["bubble-pressure.png", "side-number.png", "avalanche-size.png", "t1-rate.png"];

#[test]
fn plots_are_drawn_and_not_overwritten_without_force() {
    let (_, path) = recording("plots");
    let dir = path.parent().unwrap().join("plots");
    let _ = std::fs::remove_dir_all(&dir);
    let out = stats(&path, &["--plots", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out).1);
    for name in PNGS {
        let (w, h, px) = decode_png(&dir.join(name));
        assert!(w >= 700 && h >= 400, "{name}: {w}x{h}");
        let bars = px.iter().filter(|&&p| p == foamreplay::chart::BAR).count();
        let ink = px.iter().filter(|&&p| p == [0, 0, 0]).count();
        assert!(bars > 500, "{name}: {bars} bar pixels");
        assert!(ink > 2000, "{name}: {ink} black pixels (axes, ticks, labels, title)");
    }
    // The side-number plot: three bars, at 5, 6 and 7, the middle one the tallest (its column
    // of bar colour is longer).
    let (w, h, px) = decode_png(&dir.join("side-number.png"));
    let column = |x: usize| (0..h).filter(|&y| px[y * w + x] == foamreplay::chart::BAR).count();
    let heights: Vec<usize> = (0..w).map(column).collect();
    let tallest = *heights.iter().max().unwrap();
    let centre = heights.iter().position(|&c| c == tallest).unwrap();
    assert!(centre > w / 3 && centre < 2 * w / 3, "the 6 bar is in the middle: x = {centre} of {w}");

    // Again: refused, the PNG named, nothing changed; with --force, written.
    let before = std::fs::metadata(dir.join(PNGS[0])).unwrap().modified().unwrap();
    let out = stats(&path, &["--plots", dir.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = text(&out).1;
    assert!(err.contains("bubble-pressure.png") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::metadata(dir.join(PNGS[0])).unwrap().modified().unwrap(), before);
    let out = stats(&path, &["--plots", dir.to_str().unwrap(), "--force"]);
    assert!(out.status.success(), "{}", text(&out).1);
}

#[test]
fn a_plots_directory_that_cannot_be_one_is_a_clear_error() {
    let (_, path) = recording("plots-bad");
    let file = path.parent().unwrap().join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let out = stats(&path, &["--plots", file.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = text(&out).1;
    assert!(err.contains("a-file") && err.contains("not a directory"), "{err}");
    let under = file.join("sub");
    let out = stats(&path, &["--plots", under.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = text(&out).1;
    assert!(err.contains("cannot create") && err.contains("sub"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_window_without_avalanches_draws_the_rest_and_says_so() {
    let mut s = synthetic(ITERATIONS, TRANSIENT, 1);
    s.events.clear();
    let dir = scratch("no-avalanches");
    let path = dir.join("run.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let plots = dir.join("plots");
    let _ = std::fs::remove_dir_all(&plots);
    let out = stats(&path, &["--plots", plots.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", text(&out).1);
    let r: Value = serde_json::from_str(&text(&out).0).unwrap();
    assert!(r["histograms"]["avalanche_size"].is_null(), "{}", r["histograms"]);
    assert_eq!(numbers(&r["histograms"]["t1_rate"]["t1"]).iter().sum::<f64>(), 0.0);
    assert!(text(&out).1.contains("note: no avalanche-size.png"), "{}", text(&out).1);
    assert!(!plots.join("avalanche-size.png").exists());
    for name in ["bubble-pressure.png", "side-number.png", "t1-rate.png"] {
        assert!(plots.join(name).exists(), "{name}");
    }
}
