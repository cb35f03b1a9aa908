//! foamreplay end to end, on real recordings made by the real `foamflow` binary on a small scene:
//! statistics equal to the simulator's own summary, an .rrd that the matching rerun CLI reads
//! back, a headless screenshot that shows the films where they are, the field, and the Python
//! analysis scripts. Tools that are missing (foamflow with recording, the rerun CLI, Python with
//! the requirements) skip a test with a notice, or fail it under CI=true.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::recorded::*;
use common::*;
use foamreplay::geometry::{ArcSampling, Cell};
use foamreplay::series::{McapFile, for_each_frame};
use serde_json::Value;

fn stats_json(path: &Path) -> Value {
    let out = foamreplay().args(["stats", path.to_str().unwrap(), "--json"]).output().unwrap();
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    serde_json::from_str(&stdout).unwrap()
}

#[test]
fn stats_equal_the_simulators_own_summary() {
    let Some(rec) = small() else { return };
    let r = stats_json(&rec.mcap);
    let sim = &rec.report["summary"];
    assert_eq!(r["read"]["complete"], Value::Bool(true));
    assert_eq!(r["iterations"], rec.report["iterations_done"]);
    assert_eq!(r["transient"], sim["transient"]);
    assert_eq!(r["averaged"], sim["averaged"]);
    for (ours, theirs) in [
        ("drag", "drag"),
        ("lift", "lift"),
        ("network_drag", "network_drag"),
        ("network_lift", "network_lift"),
        ("pressure_drag", "pressure_drag"),
        ("pressure_lift", "pressure_lift"),
        ("drag_paper", "drag_paper"),
        ("pressure_drag_paper", "pressure_drag_paper"),
        ("torque", "torque"),
    ] {
        let (a, b) = (&r["forces"][ours], &sim["forces"][theirs]);
        for k in ["mean", "std", "stderr_naive", "stderr"] {
            assert!(
                close(a[k].as_f64().unwrap(), b[k].as_f64().unwrap(), 1e-12),
                "{ours}.{k}: foamreplay {} vs foamflow {}",
                a[k],
                b[k]
            );
        }
        assert_eq!(a["block_size"], b["block_size"], "{ours}");
        assert_eq!(a["plateau"], b["plateau"], "{ours}");
    }
    assert!(close(r["energy"]["mean"].as_f64().unwrap(), sim["energy"]["mean"].as_f64().unwrap(), 1e-12));
    assert!(close(
        r["forces"]["momentum_residual"]["mean"].as_f64().unwrap(),
        sim["momentum"]["residual"]["mean"].as_f64().unwrap(),
        1e-9
    ));
    for k in ["t1", "foot_on", "foot_off", "pinch_off"] {
        assert_eq!(r["topology"][k], sim["topology"][k], "{k}");
    }
    assert!(close(
        r["topology"]["t1_per_iteration"]["mean"].as_f64().unwrap(),
        sim["topology"]["t1_per_iteration"]["mean"].as_f64().unwrap(),
        1e-12
    ));
    // The residual reached is the solver's tolerance or better.
    assert!(r["solver"]["force_residual"]["worst"].as_f64().unwrap() < 1e-6);
    // One stationarity test (crates/foamstats) on the same drag: the same verdict and numbers
    // (to 1e-12 relative: the recorded drag is the simulator's, bit for bit) and the same warning.
    let (a, b) = (&r["stationarity"], &sim["stationarity"]);
    assert!(a.is_object(), "no stationarity in foamreplay stats: {r}");
    for k in ["quantity", "blocks", "block_iterations", "steady"] {
        assert_eq!(a[k], b[k], "stationarity.{k}");
    }
    for k in ["slope", "slope_stderr", "drift", "drift_stderr"] {
        assert!(close(a[k].as_f64().unwrap(), b[k].as_f64().unwrap(), 1e-12), "stationarity.{k}: {a} vs {b}");
    }
    assert_eq!(r["warning"], sim["stationarity_warning"]);
}

#[test]
fn a_cut_real_recording_gives_a_partial_report() {
    let Some(rec) = small() else { return };
    let bytes = std::fs::read(&rec.mcap).unwrap();
    let cut = scratch("real-cut").join("half.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = foamreplay().args(["stats", cut.to_str().unwrap(), "--json"]).output().unwrap();
    let (stdout, stderr) = text(&out);
    match out.status.code() {
        Some(0) => {
            let r: Value = serde_json::from_str(&stdout).unwrap();
            assert_eq!(r["read"]["complete"], Value::Bool(false));
            assert!(stderr.contains("warning") && stderr.contains("read only"), "{stderr}");
            assert!(r["read"]["last_iteration"].as_u64().unwrap() < rec.report["iterations_done"].as_u64().unwrap());
        }
        Some(1) => assert!(stderr.starts_with("error: ") && stderr.contains("half.mcap"), "{stderr}"),
        other => panic!("exit {other:?}: {stderr}"),
    }
}

fn save_rrd(rec: &Recorded, name: &str) -> PathBuf {
    let rrd = scratch("rrd").join(format!("{name}.rrd"));
    let out = foamreplay()
        .args(["view", rec.mcap.to_str().unwrap(), "--save", rrd.to_str().unwrap(), "--force"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out).1);
    rrd
}

#[test]
fn saved_rrd_reads_back_with_the_entities_and_frames() {
    let Some(rec) = small() else { return };
    if !rerun_cli() {
        return;
    }
    let rrd = save_rrd(rec, "readback");
    let verify = Command::new("rerun").args(["rrd", "verify", rrd.to_str().unwrap()]).output().unwrap();
    assert!(verify.status.success(), "rerun rrd verify: {}", text(&verify).1);
    let rows = rrd_rows(&rrd);
    let r = stats_json(&rec.mcap);
    let frames = r["read"]["frames"].as_u64().unwrap() as usize;
    let forces = r["read"]["forces"].as_u64().unwrap() as usize;
    let solver = r["read"]["solver"].as_u64().unwrap() as usize;
    assert!(frames >= 2);
    assert_eq!(rows.get("/foam/films"), Some(&frames), "{rows:?}");
    assert_eq!(rows.get("/foam/bubbles"), Some(&frames), "{rows:?}");
    assert_eq!(rows.get("/foam/bubble_info"), Some(&frames), "one hover point batch a frame: {rows:?}");
    for e in ["/foam/flow", "/foam/colour_bar", "/foam/colour_bar/labels"] {
        assert!(rows.get(e).is_some_and(|&n| n >= 1), "{e} missing: {rows:?}");
    }
    for e in ["/foam/walls", "/foam/obstacle", "/foam/obstacle_fill", "/foam/push_line"] {
        assert!(rows.get(e).is_some_and(|&n| n >= 1), "{e} missing: {rows:?}");
    }
    for e in [
        "/plots/forces/drag",
        "/plots/forces/lift",
        "/plots/forces/network_drag",
        "/plots/forces/network_lift",
        "/plots/forces/pressure_drag",
        "/plots/forces/pressure_lift",
        "/plots/torque/torque",
        "/plots/momentum/residual",
    ] {
        // One row per iteration, plus the static series style.
        assert_eq!(rows.get(e), Some(&(forces + 1)), "{e}: {rows:?}");
    }
    assert_eq!(rows.get("/plots/solver/newton_steps"), Some(&(solver + 1)), "{rows:?}");
    assert_eq!(rows.get("/foam/events"), Some(&solver), "{rows:?}");
    assert!(rows.get("/foam/forces").is_some_and(|&n| n == forces + 1), "{rows:?}");
}

#[test]
fn headless_screenshot_shows_the_films_where_they_are() {
    let Some(rec) = small() else { return };
    if !rerun_cli() {
        return;
    }
    // Through `foamreplay shot`, as a user takes one: it shoots again when the viewer shot
    // before the recording had loaded.
    let shot = scratch("rrd").join("shot.png");
    let mut cmd = foamreplay();
    cmd.args(["shot", rec.mcap.to_str().unwrap(), "-o", shot.to_str().unwrap(), "--size", "1280x800", "--force"]);
    let out = output_within(&mut cmd, 420, &scratch("screenshot"));
    let ok = out.as_ref().is_some_and(|o| o.status.success()) && shot.exists();
    let why = out.as_ref().map_or("no screenshot within 420 s".to_string(), |o| text(o).1.trim().to_string());
    if !require(&format!("headless rendering (apt-get install mesa-vulkan-drivers): {why}"), ok) {
        return;
    }
    let (w, h, px) = decode_png(&shot);
    let dark = |p: [u8; 3]| p.iter().all(|&c| c < 70);
    // The foam view is in the left 3/5 of the window, on a white background (the rest of the
    // viewer is dark); the walls are the two long dark horizontal lines inside it.
    let white = |p: [u8; 3]| p.iter().all(|&c| c > 240);
    let view_w = w * 3 / 5;
    // Rows and columns that are largely white: the view (white text of the viewer's own UI is
    // too sparse to count).
    let rows: Vec<usize> =
        (0..h).filter(|&y| (0..view_w).filter(|&x| white(px[y * w + x])).count() > view_w / 4).collect();
    let (wy0, wy1) = (*rows.first().unwrap_or(&0), *rows.last().unwrap_or(&0));
    let cols: Vec<usize> =
        (0..view_w).filter(|&x| (wy0..=wy1).filter(|&y| white(px[y * w + x])).count() > (wy1 - wy0) / 4).collect();
    let (wx0, wx1) = (*cols.first().unwrap_or(&0), *cols.last().unwrap_or(&0));
    assert!(wx1 > wx0 + 200 && wy1 > wy0 + 200, "no white foam view in the screenshot ({shot:?})");
    let mut wall_rows = Vec::new();
    for y in wy0..=wy1 {
        let mut run = 0;
        let mut best = (0, 0, 0); // (length, start, end)
        for x in wx0..=wx1 {
            if dark(px[y * w + x]) {
                run += 1;
                if run > best.0 {
                    best = (run, x + 1 - run, x);
                }
            } else {
                run = 0;
            }
        }
        if best.0 > (wx1 - wx0) / 3 {
            wall_rows.push((y, best.1, best.2));
        }
    }
    assert!(!wall_rows.is_empty(), "no wall lines in the screenshot: blank or no foam ({shot:?})");
    let top = wall_rows.iter().take_while(|r| r.0 <= wall_rows[0].0 + 20).collect::<Vec<_>>();
    let bottom = wall_rows.iter().rev().take_while(|r| r.0 + 20 >= wall_rows.last().unwrap().0).collect::<Vec<_>>();
    let mid = |rows: &[&(usize, usize, usize)]| rows.iter().map(|r| r.0 as f64).sum::<f64>() / rows.len() as f64;
    let (y_top, y_bottom) = (mid(&top), mid(&bottom));
    assert!(y_bottom - y_top > 100.0, "walls at rows {y_top} and {y_bottom}");
    // Looking straight down on the cell's centre: the centre of the view is the cell's centre,
    // and the scale follows from the walls (square pixels).
    let x_centre = 0.5 * (wx0 + wx1) as f64;
    let y_centre = 0.5 * (wy0 + wy1) as f64;
    assert!((0.5 * (y_top + y_bottom) - y_centre).abs() < 4.0, "walls not centred: {y_top} {y_bottom} {y_centre}");

    // The last frame's films, mapped by the walls onto the screenshot.
    let file = McapFile::open(&rec.mcap).unwrap();
    let series = foamreplay::series::Series::read(&file).unwrap();
    let (cell, periodic_y): (Cell, bool) = foamreplay::view::cell_of(series.run()).unwrap();
    let mut last = None;
    for_each_frame(&file, |f| {
        last = Some(f);
        Ok(())
    })
    .unwrap();
    let last = last.unwrap();
    let films = cell.films(last.network.as_ref().unwrap()).unwrap();
    let scale = (y_bottom - y_top) / cell.period_y;
    let y_mid = 0.5 * (y_top + y_bottom);
    let to_px =
        |p: [f64; 2]| (x_centre + (p[0] - 0.5 * cell.length) * scale, y_mid - (p[1] - 0.5 * cell.period_y) * scale);
    // The walls end where the channel does (give or take their round caps).
    let wall_row = top[top.len() / 2].0;
    let dark_in_row: Vec<usize> = (wx0..=wx1).filter(|&x| dark(px[wall_row * w + x])).collect();
    let (x_left, x_right) = (to_px([0.0, 0.0]).0, to_px([cell.length, 0.0]).0);
    assert!((dark_in_row[0] as f64 - x_left).abs() < 12.0, "wall starts at {} not {x_left}", dark_in_row[0]);
    let end = *dark_in_row.last().unwrap() as f64;
    assert!((end - x_right).abs() < 12.0, "wall ends at {end} not {x_right}");
    let near_dark = |x: f64, y: f64, r: i64| {
        let (x, y) = (x.round() as i64, y.round() as i64);
        (-r..=r).any(|dy| {
            (-r..=r).any(|dx| {
                let (xx, yy) = (x + dx, y + dy);
                xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h && dark(px[yy as usize * w + xx as usize])
            })
        })
    };
    let (mut on, mut total) = (0, 0);
    let mut pieces = Vec::new();
    for f in &films {
        cell.clip_polyline_to_cell(f, periodic_y, &mut pieces);
    }
    for piece in &pieces {
        for seg in piece.windows(2) {
            for t in [0.25, 0.5, 0.75] {
                let p = [seg[0][0] + t * (seg[1][0] - seg[0][0]), seg[0][1] + t * (seg[1][1] - seg[0][1])];
                let (x, y) = to_px(p);
                total += 1;
                on += usize::from(near_dark(x, y, 3));
            }
        }
    }
    assert!(on as f64 > 0.9 * total as f64, "only {on} of {total} film points are on dark pixels ({shot:?})");

    // Between the films the bubbles are shaded by pressure: coloured, both reddish and bluish,
    // and not dark.
    let (mut red, mut blue, mut inside, mut dark_inside) = (0, 0, 0, 0);
    for y in (y_top as usize + 10)..(y_bottom as usize - 10) {
        for x in (x_left as usize + 10)..(x_right as usize - 10) {
            let p = px[y * w + x];
            inside += 1;
            if dark(p) {
                dark_inside += 1;
            } else if p[0] as i32 - p[2] as i32 > 25 {
                red += 1;
            } else if p[2] as i32 - p[0] as i32 > 25 {
                blue += 1;
            }
        }
    }
    assert!(dark_inside < inside / 3, "too dark: {dark_inside} of {inside}");
    assert!(red > inside / 50 && blue > inside / 50, "bubbles not shaded: {red} red, {blue} blue of {inside}");
}

#[test]
fn field_of_a_real_run_has_no_gaps_but_the_obstacle() {
    let Some(rec) = small() else { return };
    let prefix = scratch("real-field").join("small");
    let out = foamreplay()
        .args(["field", rec.mcap.to_str().unwrap(), "--nx", "40", "--force", "-o", prefix.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out).1);
    let csv = std::fs::read_to_string(prefix.with_extension("csv")).unwrap();
    assert!(!csv.contains("NaN") && !csv.contains("inf"));
    let file = McapFile::open(&rec.mcap).unwrap();
    let series = foamreplay::series::Series::read(&file).unwrap();
    let ob = series.run().obstacle.as_ref().unwrap();
    let c = ob.centre.unwrap();
    let radius = (ob.area / std::f64::consts::PI).sqrt();
    let mut rows = 0;
    for line in csv.lines().skip(1) {
        let v: Vec<&str> = line.split(',').collect();
        let (x, y, cov): (f64, f64, f64) = (v[0].parse().unwrap(), v[1].parse().unwrap(), v[3].parse().unwrap());
        let d = (x - c.x).hypot(y - c.y);
        if d > radius * 1.2 {
            assert!((cov - 1.0).abs() < 1e-6, "a gap at ({x}, {y}): coverage {cov}");
            assert!(!v[2].is_empty());
        }
        if d < radius * 0.5 {
            assert!(cov < 1e-9 && v[2].is_empty(), "foam inside the obstacle at ({x}, {y})");
        }
        rows += 1;
    }
    assert_eq!(rows, 40 * 30);
    assert!(prefix.with_extension("png").exists());
}

#[test]
fn analysis_scripts_draw_the_figures() {
    let Some(rec) = small() else { return };
    if !python_ready() {
        return;
    }
    let scripts = repo_root().join("tools/analysis");
    let dir = scratch("analysis");
    let fig2b = dir.join("fig2b.png");
    let described = dir.join("fig2b.json");
    let out = Command::new("python3")
        .arg(scripts.join("fig2b.py"))
        .args([rec.mcap.to_str().unwrap(), "-o", fig2b.to_str().unwrap(), "--describe", described.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "fig2b.py: {}", text(&out).1);
    let (w, h, px) = decode_png(&fig2b);
    assert!(w > 400 && h > 300);
    assert!(px.iter().filter(|p| p[0] < 100 && p[1] < 100 && p[2] < 100).count() > 1000, "fig2b is blank");
    // Its axes, legend and mean lines: each mean line at foamreplay's mean of that series (to
    // 1e-9: both sum the same recorded doubles, in another order), over the averaged iterations.
    let d: Value = serde_json::from_str(&std::fs::read_to_string(&described).unwrap()).unwrap();
    let stats = stats_json(&rec.mcap);
    let axes = d["axes"].as_array().unwrap();
    assert_eq!(axes.len(), 2);
    let title = axes[0]["title"].as_str().unwrap();
    assert!(title.starts_with("small-flow.toml:") && !title.contains('/'), "the scene's name, not a path: {title}");
    for (ax, force) in axes.iter().zip(["drag", "lift"]) {
        assert!(ax["ylabel"].as_str().unwrap().contains("tension units"), "{ax}");
        assert_eq!(axes[1]["xlabel"], "iteration");
        let legend: Vec<&str> = ax["legend"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
        for (part, key) in [
            (force, force.to_string()),
            ("network part", format!("network_{force}")),
            ("pressure part", format!("pressure_{force}")),
        ] {
            assert!(legend.contains(&part), "{legend:?}");
            let label = legend
                .iter()
                .find(|l| l.starts_with(&format!("{part}: mean ")))
                .unwrap_or_else(|| panic!("no mean of {part}: {legend:?}"));
            let line = &ax["lines"][label];
            let y = line["y"][0].as_f64().unwrap();
            let ours = stats["forces"][&key]["mean"].as_f64().unwrap();
            assert!(close(y, ours, 1e-9), "{label}: {y} against foamreplay's {ours}");
            assert_eq!(line["x"][0].as_f64().unwrap(), stats["averaged_iterations"][0].as_f64().unwrap());
            assert_eq!(line["x"][1].as_f64().unwrap(), stats["averaged_iterations"][1].as_f64().unwrap());
        }
    }

    // Figure 3 needs runs of different obstacle sizes: the small scene with a larger obstacle.
    let Some(bigger) = record("small-flow-ar8", &small_scene().replace("area_ratio = 4.0", "area_ratio = 8.0")) else {
        return;
    };
    let fig3 = dir.join("fig3.png");
    let points = dir.join("fig3.csv");
    let out = Command::new("python3")
        .arg(scripts.join("fig3.py"))
        .args([rec.mcap.to_str().unwrap(), bigger.mcap.to_str().unwrap()])
        .args(["-o", fig3.to_str().unwrap(), "--csv", points.to_str().unwrap()])
        .args(["--describe", dir.join("fig3.json").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "fig3.py: {}", text(&out).1);
    assert!(decode_png(&fig3).0 > 400);
    // One series per shape and part (both runs are circles), each through the runs' means.
    let d: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("fig3.json")).unwrap()).unwrap();
    let ax = &d["axes"][0];
    let legend: Vec<&str> = ax["legend"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(legend, ["circle: total", "circle: network", "circle: pressure"]);
    assert!(
        ax["xlabel"].as_str().unwrap().contains("H / d_b") && ax["ylabel"].as_str().unwrap().contains("tension units")
    );
    for (label, key) in
        [("circle: total", "drag"), ("circle: network", "network_drag"), ("circle: pressure", "pressure_drag")]
    {
        let ys: Vec<f64> = ax["lines"][label]["y"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let ours: Vec<f64> =
            [rec, &bigger].iter().map(|r| stats_json(&r.mcap)["forces"][key]["mean"].as_f64().unwrap()).collect();
        assert_eq!(ys.len(), 2, "{label}");
        // The runs are sorted by H/d_b: area ratio 4 first.
        assert!(close(ys[0], ours[0], 1e-9) && close(ys[1], ours[1], 1e-9), "{label}: {ys:?} against {ours:?}");
    }
    // Its points are each run's mean drag after the transient, as foamreplay computes it, at
    // H / d_b = sqrt(area ratio) for a circle.
    let csv = std::fs::read_to_string(&points).unwrap();
    let rows: Vec<Vec<String>> = csv.lines().skip(1).map(|l| l.split(',').map(String::from).collect()).collect();
    assert_eq!(rows.len(), 2);
    for (row, (recording, ar)) in rows.iter().zip([(rec, 4.0f64), (&bigger, 8.0)]) {
        let x: f64 = row[0].parse().unwrap();
        assert!((x - ar.sqrt()).abs() < 1e-3 * ar.sqrt(), "H/d_b {x} for area ratio {ar}");
        let drag: f64 = row[1].parse().unwrap();
        let ours = stats_json(&recording.mcap)["forces"]["drag"]["mean"].as_f64().unwrap();
        assert!(close(drag, ours, 1e-6), "fig3 drag {drag} vs foamreplay {ours}");
    }
}

/// Every bubble polygon (films sampled as arcs, obstacle contacts following the outline) has the
/// bubble's recorded area in every frame, once the area between each sampled arc and the true
/// arc is added back: the pictures and the field use the true bubble shapes.
#[test]
fn bubble_polygons_have_the_recorded_areas() {
    let Some(rec) = small() else { return };
    let file = McapFile::open(&rec.mcap).unwrap();
    let series = foamreplay::series::Series::read(&file).unwrap();
    let (cell, _) = foamreplay::view::cell_of(series.run()).unwrap();
    let length = cell.length;
    let mut frames = 0;
    let mut worst = (0.0f64, 0, 0);
    let status = for_each_frame(&file, |f| {
        let n = f.network.as_ref().unwrap();
        let polys = cell.bubbles(n, ArcSampling::Area).unwrap();
        let areas = &f.bubbles.as_ref().unwrap().area;
        assert_eq!(polys.len(), areas.len());
        let mut offset = 0;
        for (b, (poly, &area)) in polys.iter().zip(areas).enumerate() {
            let (mut a, _) = foamreplay::geometry::area_centroid(poly);
            let count = n.bubble_side_count[b] as usize;
            for &side in &n.bubble_sides[offset..offset + count] {
                if side == 0 {
                    continue;
                }
                let k = side.unsigned_abs() as usize - 1;
                let (s, e) = (n.film_start[k] as usize, n.film_end[k] as usize);
                let dx = n.vertex_x[e] + n.film_shift_x[k] as f64 * length - n.vertex_x[s];
                let c = dx.hypot(n.vertex_y[e] - n.vertex_y[s]);
                let phi = n.film_phi[k];
                let pieces = foamreplay::geometry::arc_pieces(phi, ArcSampling::Area) as f64;
                if phi != 0.0 {
                    let r = c / (2.0 * phi.sin().abs());
                    let theta = 2.0 * phi.abs() / pieces;
                    // Bulging right of start -> end: outward for the left bubble (side > 0).
                    a += pieces * 0.5 * r * r * (theta - theta.sin()) * phi.signum() * (side.signum() as f64);
                }
            }
            offset += count;
            let err = (a - area).abs() / area;
            if err > worst.0 {
                worst = (err, f.iteration as usize, b);
            }
        }
        frames += 1;
        Ok(())
    });
    assert!(status.unwrap().complete());
    assert!(frames > 10);
    // What is left is the outline's sampling (1024 chords around the obstacle).
    assert!(worst.0 < 2e-5, "bubble {} at iteration {}: relative area error {}", worst.2, worst.1, worst.0);
}

/// Damaged copies of a real recording (seeded: cuts, single bit flips, zeroed blocks): the
/// reading path hands out a prefix of the undamaged file's messages, never says "complete" of a
/// damaged file, and the statistics are exactly those of that prefix (never a number from a
/// chunk that fails its CRC); with every message read (damage after the data) the field is the
/// undamaged file's, to the byte.
#[test]
fn damaged_real_recordings_give_the_numbers_of_a_prefix() {
    use foamreplay::field::{FieldOptions, Quantity, field};
    use foamreplay::series::Series;
    use foamreplay::stats::Report;
    let Some(rec) = small() else { return };
    let bytes = std::fs::read(&rec.mcap).unwrap();
    let whole = McapFile::open(&rec.mcap).unwrap();
    let mut all: Vec<(String, u64, Vec<u8>)> = Vec::new();
    whole
        .scan(|t, l, d| {
            all.push((t.to_string(), l, d.to_vec()));
            Ok(())
        })
        .unwrap();
    let numbers = |s: &Series| {
        Report::of(s, "f", None).map(|r| {
            let mut v = serde_json::to_value(r).unwrap();
            v.as_object_mut().unwrap().remove("read");
            v
        })
    };
    let options = FieldOptions {
        quantity: Quantity::Pressure,
        transient: None,
        nx: Some(16),
        ny: None,
        pixels: Some(1),
        rest: Default::default(),
    };
    let full_field = field(&whole, &options).unwrap().to_csv();
    let dir = scratch("damaged-real");
    let path = dir.join("damaged.mcap");
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = |m: usize| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x % m as u64) as usize
    };
    let (mut partial, mut summary_only) = (0, 0);
    for k in 0..300 {
        let at = next(bytes.len());
        let damaged = match k % 5 {
            0 => bytes[..at].to_vec(),
            1 => {
                let mut d = bytes.clone();
                let end = (at + 1 + next(2048)).min(d.len());
                d[at..end].fill(0);
                d
            }
            // Every tenth flip in the last kilobyte: the summary and footer.
            _ if k % 10 == 2 => {
                let mut d = bytes.clone();
                d[bytes.len() - 1 - next(1024)] ^= 1 << (k % 8);
                d
            }
            _ => {
                let mut d = bytes.clone();
                d[at] ^= 1 << (k % 8);
                d
            }
        };
        std::fs::write(&path, &damaged).unwrap();
        let Ok(file) = McapFile::open(&path) else {
            assert!(damaged.len() < 8 || damaged[..8] != bytes[..8], "mutation {k}: refused");
            continue;
        };
        let mut seen = 0;
        let status = file
            .scan(|t, l, d| {
                assert!(
                    all.get(seen).is_some_and(|m| (m.0.as_str(), m.1, &m.2[..]) == (t, l, d)),
                    "mutation {k}: message {seen}"
                );
                seen += 1;
                Ok(())
            })
            .unwrap();
        assert_eq!(seen, status.messages);
        if damaged != bytes {
            assert!(!status.complete(), "mutation {k}: damage unnoticed");
        }
        if status.all_messages {
            assert_eq!(seen, all.len(), "mutation {k}");
            summary_only += 1;
        } else if !status.complete() {
            partial += 1;
        }
        let mut prefix = Series::default();
        for (t, _, d) in &all[..seen] {
            prefix.take(t, d, &mut |_, _| Ok(())).unwrap();
        }
        match Series::read(&file) {
            Ok(s) => {
                let (a, b) = (numbers(&s), numbers(&prefix));
                assert_eq!(a.as_ref().ok(), b.as_ref().ok(), "mutation {k}: other numbers than the prefix's");
                assert_eq!(a.is_err(), b.is_err());
            }
            Err(e) => assert!(prefix.run.is_none(), "mutation {k}: {e}"),
        }
        if status.all_messages {
            assert_eq!(field(&file, &options).unwrap().to_csv(), full_field, "mutation {k}: the field differs");
        }
    }
    assert!(partial >= 100 && summary_only >= 10, "{partial} partial readings, {summary_only} of every message");
}
