//! foamreplay on synthetic recordings built from the generated types: geometry, statistics equal
//! to the numbers computed directly from the messages, the field, and bad or cut files.

mod common;

use common::*;
use foamreplay::geometry::{ArcSampling, Cell, area_centroid};
use serde_json::Value;

/// A port nobody listens on: bound, noted and released.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn segment_area(c: f64, phi: f64) -> f64 {
    let r = c / (2.0 * phi.sin());
    0.5 * r * r * (2.0 * phi - (2.0 * phi).sin())
}

#[test]
fn bubble_polygons_follow_films_contacts_and_the_periodic_boundary() {
    let cell = Cell { length: 1.0, period_y: 1.0, outline: None };
    for phi in [0.0, 0.3, -0.4] {
        let (network, _) = two_bubbles(phi, [0.0, 0.0]);
        let polys = cell.bubbles(&network, ArcSampling::Area).unwrap();
        assert_eq!(polys.len(), 2);
        // The film is sampled as n chords of angle theta each: the polygon holds the circular
        // segment less the n small segments between chords and arc.
        let n = foamreplay::geometry::arc_pieces(phi, ArcSampling::Area) as f64;
        let seg = if phi == 0.0 {
            0.0
        } else {
            let r = 1.0 / (2.0 * phi.sin());
            let theta = 2.0 * phi.abs() / n;
            (segment_area(1.0, phi.abs()) - n * 0.5 * r * r * (theta - theta.sin())) * phi.signum()
        };
        // Counter-clockwise (positive area); a film bulging right of its upward direction (+x) takes
        // area from B and gives it to A.
        let (a, ca) = area_centroid(&polys[0]);
        let (b, cb) = area_centroid(&polys[1]);
        assert!((a - (0.5 + seg)).abs() < 1e-12, "phi {phi}: A {a}, expected {}", 0.5 + seg);
        assert!((b - (0.5 - seg)).abs() < 1e-12, "phi {phi}: B {b}");
        assert!((a + b - 1.0).abs() < 1e-12);
        // B crosses x = 1 (its left film is the image of the film at x = 0).
        assert!(ca[0] < 0.5 && cb[0] > 0.5, "{ca:?} {cb:?}");
        // Every point lies in the channel.
        for p in polys.iter().flatten() {
            assert!(p[1] >= -1e-12 && p[1] <= 1.0 + 1e-12 && p[0] >= -1e-12 && p[0] <= 1.0 + 1e-12, "{p:?}");
        }
    }
}

/// Sampled arcs lie on the film's circle, bulge to the right and turn at most `ARC_STEP` a
/// piece; for areas they also stay within `ARC_SAGITTA` of the chord from the arc, nearly
/// straight films included.
#[test]
fn arcs_bulge_to_the_right_with_the_recorded_sagitta() {
    use foamreplay::geometry::{ARC_SAGITTA, ARC_STEP, arc_pieces, arc_points};
    let mut pts = Vec::new();
    for sampling in [ArcSampling::Drawing, ArcSampling::Area] {
        for phi in [0.5f64, 0.049, 0.01, 0.003, 1e-9] {
            pts.clear();
            arc_points([0.0, 0.0], [0.0, 1.0], phi, sampling, &mut pts);
            assert_eq!(pts.len(), arc_pieces(phi, sampling) + 1);
            assert_eq!(pts.first(), Some(&[0.0, 0.0]));
            assert_eq!(pts.last(), Some(&[0.0, 1.0]));
            let r = 1.0 / (2.0 * phi.sin());
            let centre = [-r * phi.cos(), 0.5]; // left of the upward chord: the arc bulges to +x
            for p in &pts {
                let d = (p[0] - centre[0]).hypot(p[1] - centre[1]);
                assert!((d - r).abs() < 1e-12 * r.max(1.0), "phi {phi}: {p:?} at {d}, radius {r}");
                assert!(p[0] >= -1e-15);
            }
            assert!(2.0 * phi / (pts.len() - 1) as f64 <= ARC_STEP + 1e-15, "phi {phi}");
            if sampling == ArcSampling::Area {
                // Each piece's middle is at most ARC_SAGITTA (of the chord, 1) from the arc.
                for w in pts.windows(2) {
                    let m = [0.5 * (w[0][0] + w[1][0]), 0.5 * (w[0][1] + w[1][1])];
                    let off = r - (m[0] - centre[0]).hypot(m[1] - centre[1]);
                    assert!(off <= ARC_SAGITTA + 1e-12 * r.max(1.0), "phi {phi}: a piece {off} from the arc");
                }
            }
            if pts.len() % 2 == 1 {
                // An even number of pieces has a point at the arc's middle.
                let sagitta = pts.iter().map(|p| p[0]).fold(0.0, f64::max);
                assert!((sagitta - r * (1.0 - phi.cos())).abs() < 1e-12, "phi {phi}: {sagitta}");
            }
        }
    }
    // For drawing, a film of phi < 0.05 is its chord (1.2e-2 of it from the arc at 0.049); for
    // areas it has four pieces.
    assert_eq!((arc_pieces(0.049, ArcSampling::Drawing), arc_pieces(0.049, ArcSampling::Area)), (1, 4));
    assert_eq!((arc_pieces(0.5, ArcSampling::Drawing), arc_pieces(0.5, ArcSampling::Area)), (10, 12));
    assert_eq!((arc_pieces(0.0, ArcSampling::Area), arc_pieces(1e-9, ArcSampling::Area)), (1, 1));
}

fn json(args: &[&str]) -> Value {
    let out = foamreplay().args(args).output().unwrap();
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "foamreplay {args:?} failed: {stderr}");
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("not JSON ({e}): {stdout}"))
}

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (m, (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300)
}

/// Checks a stats report against the numbers computed directly from the messages up to
/// iteration `last` (inclusive), averaged after `transient`.
fn check_report(r: &Value, s: &Synthetic, transient: u32, last: u32) {
    let kept: Vec<usize> =
        (0..s.forces.len()).filter(|&i| s.forces[i].iteration > transient && s.forces[i].iteration <= last).collect();
    assert_eq!(r["averaged"].as_u64().unwrap() as usize, kept.len());
    type Getter<'a> = Box<dyn Fn(usize) -> f64 + 'a>;
    let series: Vec<(&str, Getter)> = vec![
        ("drag", Box::new(|i| s.forces[i].drag)),
        ("lift", Box::new(|i| s.forces[i].lift)),
        ("network_drag", Box::new(|i| s.forces[i].network.unwrap().x)),
        ("network_lift", Box::new(|i| s.forces[i].network.unwrap().y)),
        ("pressure_drag", Box::new(|i| s.forces[i].pressure_exact.unwrap().x)),
        ("pressure_lift", Box::new(|i| s.forces[i].pressure_exact.unwrap().y)),
        ("pressure_drag_paper", Box::new(|i| s.forces[i].pressure_paper.unwrap().x)),
        ("drag_paper", Box::new(|i| s.forces[i].drag_paper)),
        ("torque", Box::new(|i| s.forces[i].torque)),
        ("momentum_residual", Box::new(|i| s.forces[i].momentum_residual.unwrap())),
    ];
    for (name, get) in &series {
        let x: Vec<f64> = kept.iter().map(|&i| get(i)).collect();
        let (m, sd) = mean_std(&x);
        let stat = &r["forces"][name];
        assert!(close(stat["mean"].as_f64().unwrap(), m), "{name} mean {} vs {m}", stat["mean"]);
        assert!(close(stat["std"].as_f64().unwrap(), sd), "{name} std {} vs {sd}", stat["std"]);
        assert_eq!(stat["count"].as_u64().unwrap() as usize, x.len());
        let naive = sd / (x.len() as f64).sqrt();
        assert!(close(stat["stderr_naive"].as_f64().unwrap(), naive));
    }
    // Energy, T1 rate and avalanches from the solver statistics.
    let energy: Vec<f64> = kept.iter().map(|&i| s.solver[i].energy).collect();
    assert!(close(r["energy"]["mean"].as_f64().unwrap(), mean_std(&energy).0));
    let t1: Vec<f64> = kept.iter().map(|&i| s.solver[i].t1 as f64).collect();
    assert!(close(r["topology"]["t1_per_iteration"]["mean"].as_f64().unwrap(), mean_std(&t1).0));
    let sizes: Vec<u32> = kept.iter().map(|&i| s.solver[i].t1).filter(|&t| t > 0).collect();
    let a = &r["topology"]["avalanches"];
    assert_eq!(a["count"].as_u64().unwrap() as usize, sizes.len());
    assert_eq!(a["max_size"].as_u64().unwrap() as u32, *sizes.iter().max().unwrap());
    let total_t1: u64 = s.solver.iter().filter(|m| m.iteration <= last).map(|m| m.t1 as u64).sum();
    assert_eq!(r["topology"]["t1"].as_u64().unwrap(), total_t1);
    let in_histogram: u64 = a["sizes"].as_array().unwrap().iter().map(|p| p[1].as_u64().unwrap()).sum();
    assert_eq!(in_histogram as usize, sizes.len());
    // Solver: median and worst over the push iterations read.
    let push: Vec<&foamproto::v1::SolverStats> =
        s.solver.iter().filter(|m| m.iteration >= 1 && m.iteration <= last).collect();
    let worst = push.iter().map(|m| m.newton_steps).max().unwrap();
    assert_eq!(r["solver"]["newton_steps"]["worst"].as_f64().unwrap(), worst as f64);
    let mut steps: Vec<u32> = push.iter().map(|m| m.newton_steps).collect();
    steps.sort();
    let n = steps.len();
    let median = if n % 2 == 1 { steps[n / 2] as f64 } else { 0.5 * (steps[n / 2 - 1] + steps[n / 2]) as f64 };
    assert_eq!(r["solver"]["newton_steps"]["median"].as_f64().unwrap(), median);
    let worst_res = push.iter().map(|m| m.force_residual).fold(0.0, f64::max);
    assert_eq!(r["solver"]["force_residual"]["worst"].as_f64().unwrap(), worst_res);
    let wall: f64 = push.iter().map(|m| m.wall_seconds).sum();
    assert!(close(r["solver"]["wall_seconds_total"].as_f64().unwrap(), wall));
}

#[test]
fn stats_equal_the_numbers_computed_from_the_messages() {
    let s = synthetic(400, 100, 10);
    let dir = scratch("stats");
    let path = dir.join("run.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let p = path.to_str().unwrap();

    let r = json(&["stats", p, "--json"]);
    assert_eq!(r["read"]["complete"], Value::Bool(true));
    assert_eq!(r["iterations"], 400);
    assert_eq!(r["transient"], 100);
    assert_eq!(r["read"]["frames"].as_u64().unwrap() as usize, s.frames.len());
    check_report(&r, &s, 100, 400);
    // The saw-tooth is correlated: the blocked standard error exceeds the naive one.
    let drag = &r["forces"]["drag"];
    assert!(drag["stderr"].as_f64().unwrap() > drag["stderr_naive"].as_f64().unwrap());

    // Another transient.
    let r = json(&["stats", p, "--json", "--transient", "250"]);
    check_report(&r, &s, 250, 400);

    // CSV: one row per quantity, same numbers.
    let out = foamreplay().args(["stats", p, "--csv"]).output().unwrap();
    assert!(out.status.success());
    let csv = text(&out).0;
    let header = csv.lines().next().unwrap();
    assert_eq!(header, "quantity,count,mean,std,stderr,stderr_naive,block_size,plateau,median,worst");
    let drag_row: Vec<&str> = csv.lines().find(|l| l.starts_with("drag,")).unwrap().split(',').collect();
    let r = json(&["stats", p, "--json"]);
    assert!(close(drag_row[2].parse::<f64>().unwrap(), r["forces"]["drag"]["mean"].as_f64().unwrap()));
    assert!(csv.lines().any(|l| l.starts_with("newton_steps,")));

    // The table names the quantities.
    let out = foamreplay().args(["stats", p]).output().unwrap();
    let table = text(&out).0;
    assert!(out.status.success() && table.contains("drag") && table.contains("T1 rate") && table.contains("median"));
    // In `foamflow run`'s words, not the JSON keys.
    for name in ["network drag", "pressure lift (paper)", "T1s per iteration", "Newton steps", "contacts made"] {
        assert!(table.contains(name), "{name}: {table}");
    }
    assert!(!table.contains("network_drag") && !table.contains("foot on"), "{table}");
}

#[test]
fn cut_files_give_a_partial_report_or_a_clear_error_never_a_panic() {
    let s = synthetic(300, 50, 5);
    let bytes = write_mcap(&s);
    let dir = scratch("cut");
    let mut partial = 0;
    let mut errors = 0;
    let cuts: Vec<usize> = (1..40).map(|k| k * bytes.len() / 40).chain([8, 9, 30, bytes.len() - 1]).collect();
    for (k, &cut) in cuts.iter().enumerate() {
        let path = dir.join(format!("cut{k}.mcap"));
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let out = foamreplay().args(["stats", path.to_str().unwrap(), "--json"]).output().unwrap();
        let (stdout, stderr) = text(&out);
        match out.status.code() {
            Some(0) => {
                let r: Value = serde_json::from_str(&stdout).unwrap();
                let last = r["read"]["last_iteration"].as_u64().unwrap() as u32;
                assert!(last <= 300);
                if cut < bytes.len() - 1 || r["read"]["complete"] == Value::Bool(false) {
                    assert!(stderr.contains("warning") || r["read"]["complete"] == Value::Bool(true), "{stderr}");
                }
                if r["read"]["complete"] == Value::Bool(false) {
                    assert!(r["read"]["problem"].as_str().unwrap().contains("truncated"), "{r}");
                    partial += 1;
                }
                let transient = r["transient"].as_u64().unwrap() as u32;
                check_report_prefix(&r, &s, transient, last);
            }
            Some(1) => {
                assert!(stderr.starts_with("error: "), "cut at {cut}: {stderr}");
                assert!(stderr.contains(path.to_str().unwrap()) || stderr.contains("cut"), "{stderr}");
                errors += 1;
            }
            other => panic!("cut at {cut}: exit {other:?} (a panic or a signal): {stderr}"),
        }
    }
    assert!(partial >= 20, "only {partial} partial reports");
    assert!(errors >= 1, "no file was too short for a report");
}

fn check_report_prefix(r: &Value, s: &Synthetic, transient: u32, last: u32) {
    // Statistics over the iterations read whole, forces and solver statistics (their counts are
    // in the report): a cut between the two messages of an iteration leaves it out.
    let n_forces = r["read"]["forces"].as_u64().unwrap() as u32;
    let last_force = n_forces.saturating_sub(1); // iterations 0, 1, ... in order
    let whole = last_force.min(last);
    let kept: Vec<f64> =
        s.forces.iter().filter(|f| f.iteration > transient && f.iteration <= whole).map(|f| f.drag).collect();
    assert!(!kept.is_empty());
    assert!(close(r["forces"]["drag"]["mean"].as_f64().unwrap(), mean_std(&kept).0));
    assert_eq!(r["averaged"].as_u64().unwrap() as usize, kept.len());
    assert!(last_force <= last + 1);
}

#[test]
fn bad_files_give_clear_errors() {
    let dir = scratch("bad");
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty.mcap", vec![], "not an MCAP file"),
        ("text.mcap", b"hello, this is not a recording\n".to_vec(), "not an MCAP file"),
        ("magic.mcap", [mcap::MAGIC, &[0xff; 64][..]].concat(), "no /run message"),
    ];
    for (name, bytes, expected) in cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        for cmd in ["stats", "field", "view"] {
            let mut c = foamreplay();
            c.args([cmd, path.to_str().unwrap()]);
            if cmd == "view" {
                c.args(["--save", dir.join(format!("{name}.rrd")).to_str().unwrap()]);
            }
            if cmd == "field" {
                c.args(["-o", dir.join(format!("{name}-field")).to_str().unwrap()]);
            }
            let out = c.output().unwrap();
            let stderr = text(&out).1;
            assert_eq!(out.status.code(), Some(1), "{cmd} {name}: {stderr}");
            assert!(stderr.contains(expected) && stderr.contains(name), "{cmd} {name}: {stderr}");
        }
    }
    let out = foamreplay().args(["stats", dir.join("missing.mcap").to_str().unwrap()]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out).1.contains("cannot read") && text(&out).1.contains("missing.mcap"));

    // Not finite: a NaN drag must be an error naming the iteration, never a NaN in the output.
    let mut s2 = synthetic(30, 10, 5);
    s2.forces[20].drag = f64::NAN;
    let bytes = write_mcap(&s2);
    let path = dir.join("nan.mcap");
    std::fs::write(&path, &bytes).unwrap();
    let out = foamreplay().args(["stats", path.to_str().unwrap(), "--json"]).output().unwrap();
    let (stdout, stderr) = text(&out);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stderr.contains("iteration 20") && stderr.contains("drag") && !stdout.contains("NaN"), "{stderr}");
}

/// The synthetic run of 60 iterations written to `<scratch>/<name>/run.mcap`: the directory, the
/// file and the output prefix `out` in it.
fn field_input(name: &str) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    let dir = scratch(name);
    let path = dir.join("run.mcap");
    std::fs::write(&path, write_mcap(&synthetic(60, 10, 2))).unwrap();
    let prefix = dir.join("out");
    (dir, path, prefix)
}

#[test]
fn field_averages_pressures_over_covered_area() {
    let (dir, path, prefix) = field_input("field");
    let out = foamreplay()
        .args(["field", path.to_str().unwrap(), "--nx", "20", "-o", prefix.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out).1);
    let csv = std::fs::read_to_string(dir.join("out.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("x,y,pressure,coverage"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| if v.is_empty() { f64::NAN } else { v.parse().unwrap() }).collect())
        .collect();
    assert_eq!(rows.len(), 400);
    for r in &rows {
        assert!((r[3] - 1.0).abs() < 1e-9, "full coverage everywhere: {r:?}");
        // Far from the curved film (|x - 0.5| < 0.1 / 4): bubble A (-0.1) on the left, B (+0.1) on the right.
        if r[0] < 0.45 {
            assert!((r[2] + 0.1).abs() < 1e-12, "{r:?}");
        }
        if r[0] > 0.55 {
            assert!((r[2] - 0.1).abs() < 1e-12, "{r:?}");
        }
        assert!(r[2].abs() <= 0.1 + 1e-12);
    }
    // The PNG: 20 x 20 cells of 32 pixels (the default: a map about 640 wide), blue on the
    // left, red on the right, inside the frame of axes.
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(dir.join("out.png")).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let l = foamreplay::figure::layout(20, 20, 32, 0);
    assert_eq!((l.map_width, l.map_height), (640, 640));
    assert_eq!(info.height as usize, l.height);
    let w = info.width as usize;
    let px = |x: usize, y: usize| &buf[(y * w + x) * 3..(y * w + x) * 3 + 3];
    let (left, right, middle) = (l.left + 40, l.left + 600, l.top + 320);
    assert!(px(left, middle)[2] > px(left, middle)[0], "left is blue: {:?}", px(left, middle));
    assert!(px(right, middle)[0] > px(right, middle)[2], "right is red: {:?}", px(right, middle));

    // Never overwritten without --force.
    let again = foamreplay()
        .args(["field", path.to_str().unwrap(), "--nx", "20", "-o", prefix.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(again.status.code(), Some(1));
    assert!(text(&again).1.contains("--force"));
}

#[test]
fn view_without_a_viewer_on_the_path_says_how_to_install_it() {
    let s = synthetic(20, 5, 5);
    let dir = scratch("spawn");
    let path = dir.join("run.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let empty = dir.join("empty-path");
    std::fs::create_dir_all(&empty).unwrap();
    // On a free port: a viewer of another process on the default one would be streamed to.
    let port = free_port().to_string();
    let out =
        foamreplay().args(["view", path.to_str().unwrap(), "--port", &port]).env("PATH", &empty).output().unwrap();
    let stderr = text(&out).1;
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("cannot start the rerun viewer") && stderr.contains("rerun-sdk==0.36.3"), "{stderr}");
}

#[test]
fn save_writes_an_rrd_and_never_overwrites_without_force() {
    let s = synthetic(30, 5, 3);
    let dir = scratch("save");
    let path = dir.join("run.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let rrd = dir.join("run.rrd");
    let out = foamreplay().args(["view", path.to_str().unwrap(), "--save", rrd.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "{}", text(&out).1);
    assert!(text(&out).1.contains(&format!("sent {} frames", s.frames.len())), "{}", text(&out).1);
    let bytes = std::fs::read(&rrd).unwrap();
    assert!(bytes.len() > 1000);
    let again = foamreplay().args(["view", path.to_str().unwrap(), "--save", rrd.to_str().unwrap()]).output().unwrap();
    assert_eq!(again.status.code(), Some(1));
    assert!(text(&again).1.contains("--force"));
    assert_eq!(std::fs::read(&rrd).unwrap(), bytes, "the existing file was touched");
}

#[test]
fn an_inconsistent_frame_stops_the_replay_there_with_a_warning() {
    let mut s = synthetic(30, 5, 3);
    assert_eq!(s.frames[4].iteration, 12);
    s.frames[4].network.as_mut().unwrap().film_start[0] = 99;
    let dir = scratch("bad-frame");
    let path = dir.join("run.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let rrd = dir.join("run.rrd");
    let out = foamreplay().args(["view", path.to_str().unwrap(), "--save", rrd.to_str().unwrap()]).output().unwrap();
    let stderr = text(&out).1;
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("sent 4 frames"), "{stderr}");
    assert!(
        stderr.contains("warning") && stderr.contains("iteration 12") && stderr.contains("vertex that does not exist"),
        "{stderr}"
    );

    let prefix = dir.join("field");
    let out = foamreplay()
        .args(["field", path.to_str().unwrap(), "--nx", "10", "-o", prefix.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = text(&out).1;
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("(2 frames, transient 5)") && stderr.contains("iteration 12"), "{stderr}");
}

#[test]
fn connect_to_no_viewer_gives_up_with_a_clear_error() {
    let s = synthetic(10, 2, 5);
    let dir = scratch("connect");
    let path = dir.join("run.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let port = free_port();
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let out = foamreplay()
        .args(["view", path.to_str().unwrap(), "--connect", &url])
        .env("FOAMREPLAY_VIEWER_TIMEOUT", "3")
        .output()
        .unwrap();
    let stderr = text(&out).1;
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains(&url) && stderr.contains("is it running?"), "{stderr}");
}

/// A map or picture beyond its bound is refused at once, naming the options and the limit.
#[test]
fn field_refuses_maps_beyond_its_bounds() {
    let (dir, path, prefix) = field_input("field-bounds");
    for (args, expected) in [
        (vec!["--nx", "10000", "--ny", "500"], "is 5000000 cells, more than the 4000000"),
        (vec!["--nx", "2000", "--pixels", "64"], "more than 64000000: lower --nx or --pixels"),
    ] {
        let out = foamreplay()
            .args(["field", path.to_str().unwrap(), "-o", prefix.to_str().unwrap()])
            .args(&args)
            .output()
            .unwrap();
        let (_, stderr) = text(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!dir.join("out.csv").exists() && !dir.join("out.png").exists(), "{args:?}: an output was written");
    }
}

/// `field` and `view --save` write as foamflow does: nothing but a regular file is replaced, even
/// with `--force`; a second writer of a name is refused while the first holds its lock; a
/// finished output leaves no temporary file beside it.
#[test]
fn outputs_replace_only_regular_files_and_have_one_writer() {
    let (dir, path, prefix) = field_input("field-rules");
    let mcap = path.to_str().unwrap();
    let field = |prefix: &std::path::Path| {
        foamreplay().args(["field", mcap, "--nx", "10", "--force", "-o", prefix.to_str().unwrap()]).output().unwrap()
    };
    let save = |rrd: &std::path::Path| {
        foamreplay().args(["view", mcap, "--force", "--save", rrd.to_str().unwrap()]).output().unwrap()
    };
    // A directory and a symbolic link where the outputs go.
    std::fs::create_dir(dir.join("out.png")).unwrap();
    let target = dir.join("kept.txt");
    std::fs::write(&target, b"kept").unwrap();
    std::os::unix::fs::symlink(&target, dir.join("run.rrd")).unwrap();
    let out = field(&prefix);
    let stderr = text(&out).1;
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("out.png` exists and is a directory"), "{stderr}");
    assert!(!dir.join("out.csv").exists(), "the CSV was written before the PNG was refused");
    let out = save(&dir.join("run.rrd"));
    let stderr = text(&out).1;
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("run.rrd` exists and is a symbolic link"), "{stderr}");
    assert_eq!(std::fs::read(&target).unwrap(), b"kept");

    // A writer holding the name: both commands are refused, naming the lock.
    let other = dir.join("other");
    let rrd = dir.join("other.rrd");
    {
        let _csv = foamfiles::OutputLock::acquire(&dir.join("other.csv")).unwrap();
        let _rrd = foamfiles::OutputLock::acquire(&rrd).unwrap();
        for (out, name) in [(field(&other), "other.csv"), (save(&rrd), "other.rrd")] {
            let stderr = text(&out).1;
            assert_eq!(out.status.code(), Some(1), "{stderr}");
            assert!(stderr.contains(&format!(".{name}.lock")) && stderr.contains("another process"), "{stderr}");
        }
    }
    // Released: both succeed, and only the outputs are left.
    assert!(field(&other).status.success() && save(&rrd).status.success());
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("other") || n.starts_with('.'))
        .collect();
    names.sort();
    assert_eq!(names, ["other.csv", "other.png", "other.rrd"]);
}

/// Iterations missing from every topic (here 50-59): a note names them, and only the longest
/// unbroken run after the transient (60-120) is averaged, so the blocked error bars are over
/// consecutive iterations.
#[test]
fn missing_iterations_are_named_and_not_averaged_across() {
    let mut s = synthetic(120, 20, 5);
    let gone = |i: u32| (50..=59).contains(&i);
    s.forces.retain(|f| !gone(f.iteration));
    s.solver.retain(|m| !gone(m.iteration));
    s.events.retain(|e| !gone(e.iteration));
    s.frames.retain(|f| !gone(f.iteration));
    let dir = scratch("gaps");
    let path = dir.join("gaps.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let out = foamreplay().args(["stats", path.to_str().unwrap(), "--json"]).output().unwrap();
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    let r: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(r["missing_iterations"], serde_json::json!([[50, 59]]), "{r}");
    assert_eq!(r["averaged_iterations"], serde_json::json!([60, 120]), "{r}");
    let note = r["note"].as_str().unwrap();
    assert!(
        note.contains("iterations 50-59 are missing from /solver and /forces") && note.contains("60-120"),
        "{note}"
    );
    assert!(stderr.contains("note:") && stderr.contains("50-59"), "{stderr}");
    // The numbers are those of iterations 60-120 alone.
    check_report(&r, &s, 59, 120);
    assert!(r["forces"]["drag"]["stderr"].as_f64().is_some());
    // Iterations missing from /forces alone are missing too.
    let mut s = synthetic(120, 20, 5);
    s.forces.retain(|f| f.iteration != 30);
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let r = json(&["stats", path.to_str().unwrap(), "--json"]);
    assert_eq!(r["missing_iterations"], serde_json::json!([[30, 30]]), "{r}");
    assert!(r["note"].as_str().unwrap().contains("iterations 30 are missing from /forces"), "{r}");
    assert_eq!(r["averaged_iterations"], serde_json::json!([31, 120]), "{r}");
}

/// One iteration averaged (two push iterations: the second half is one): its mean, but no
/// spread or error bar (null, empty in the CSV), and a note; never a zero error bar.
#[test]
fn a_single_averaged_iteration_has_no_error_bar() {
    let dir = scratch("single");
    let path = dir.join("two.mcap");
    std::fs::write(&path, write_mcap(&synthetic(2, 5, 1))).unwrap();
    let out = foamreplay().args(["stats", path.to_str().unwrap(), "--json"]).output().unwrap();
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    let r: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(r["averaged"], 1);
    for q in ["drag", "lift", "torque"] {
        let stat = &r["forces"][q];
        assert!(stat["mean"].is_f64() && stat["std"].is_null() && stat["stderr"].is_null(), "{q}: {stat}");
        assert!(stat["stderr_naive"].is_null(), "{q}: {stat}");
    }
    assert!(r["energy"]["stderr"].is_null());
    assert!(r["note"].as_str().unwrap().contains("no spread and no error bar"), "{r}");
    let out = foamreplay().args(["stats", path.to_str().unwrap(), "--csv"]).output().unwrap();
    let drag = text(&out).0.lines().find(|l| l.starts_with("drag,")).unwrap().to_string();
    let cells: Vec<&str> = drag.split(',').collect();
    assert_eq!((cells[1], cells[3], cells[4], cells[5]), ("1", "", "", ""), "{drag}");
    let out = foamreplay().args(["stats", path.to_str().unwrap()]).output().unwrap();
    assert!(text(&out).0.contains("no error bar") && !text(&out).0.contains("NaN"), "{}", text(&out).0);
}

/// A topic's schema name and encoding, given foamflow's name for it.
type Schemas = dyn Fn(&str, &str) -> (String, String);

/// Another schema or encoding on a foamflow topic: every command refuses the file, naming it,
/// the topic, what it found and what it expected. A channel of another topic is ignored, with a
/// note.
#[test]
fn other_schemas_are_refused_and_other_topics_ignored() {
    let s = synthetic(30, 5, 5);
    let dir = scratch("schemas");
    let cases: [(&str, &Schemas, &str); 3] = [
        (
            "package",
            &|t, n| (if t == "/forces" { "other.v1.Forces".into() } else { n.into() }, "protobuf".into()),
            "other.v1.Forces",
        ),
        ("json", &|t, n| (n.into(), if t == "/solver" { "json".into() } else { "protobuf".into() }), "`json`"),
        (
            "swapped",
            &|t, n| (if t == "/frame" { "foamflow.v1.Forces".into() } else { n.into() }, "protobuf".into()),
            "foamflow.v1.Frame",
        ),
    ];
    for (name, schema, found) in cases {
        let path = dir.join(format!("{name}.mcap"));
        std::fs::write(&path, write_mcap_with(&s, schema, None)).unwrap();
        for cmd in ["stats", "field", "view"] {
            let mut c = foamreplay();
            c.args([cmd, path.to_str().unwrap()]);
            match cmd {
                "view" => c.args(["--save", dir.join(format!("{name}.rrd")).to_str().unwrap()]),
                "field" => c.args(["-o", dir.join(format!("{name}-field")).to_str().unwrap()]),
                _ => &mut c,
            };
            let out = c.output().unwrap();
            let stderr = text(&out).1;
            assert_eq!(out.status.code(), Some(1), "{cmd} {name}: {stderr}");
            assert!(stderr.contains(path.to_str().unwrap()) && stderr.contains(found), "{cmd} {name}: {stderr}");
            assert!(stderr.contains("not a foamflow recording"), "{cmd} {name}: {stderr}");
        }
    }
    let path = dir.join("extra.mcap");
    let plain = |_: &str, n: &str| (n.to_string(), "protobuf".to_string());
    std::fs::write(&path, write_mcap_with(&s, plain, Some(("/camera", "sensor.Image", "json")))).unwrap();
    let out = foamreplay().args(["stats", path.to_str().unwrap(), "--json"]).output().unwrap();
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("note:") && stderr.contains("/camera") && stderr.contains("ignored"), "{stderr}");
    let r: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(r["read"]["complete"], true);
    assert!(r["read"]["notes"][0].as_str().unwrap().contains("/camera"), "{r}");
    check_report(&r, &s, 5, 30);
}

/// A chunk that fails its CRC is never used: the report covers the messages before it, and
/// says the reading stopped there. Damage after the data (the summary) keeps every message: the
/// same numbers as the undamaged file, and a warning that says all of them were read.
#[test]
fn a_failing_chunk_is_never_used_and_summary_damage_keeps_everything() {
    let s = synthetic(200, 20, 5);
    let bytes = write_mcap(&s);
    let dir = scratch("crc");
    let whole = dir.join("whole.mcap");
    std::fs::write(&whole, &bytes).unwrap();
    let full = json(&["stats", whole.to_str().unwrap(), "--json"]);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunk = &summary.chunk_indexes[summary.chunk_indexes.len() / 2];
    let mut damaged = bytes.clone();
    damaged[(chunk.chunk_start_offset + chunk.chunk_length / 2) as usize] ^= 0x10;
    let path = dir.join("crc.mcap");
    std::fs::write(&path, &damaged).unwrap();
    let out = foamreplay().args(["stats", path.to_str().unwrap(), "--json"]).output().unwrap();
    let (stdout, stderr) = text(&out);
    assert!(out.status.success(), "{stderr}");
    let r: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!((&r["read"]["complete"], &r["read"]["all_messages"]), (&Value::Bool(false), &Value::Bool(false)));
    // A CRC failure, or a zstd frame that no longer decompresses: either way the chunk is left out.
    assert!(r["read"]["problem"].as_str().unwrap().contains("chunk"), "{r}");
    assert!(stderr.contains("warning") && stderr.contains("read only") && stderr.contains("chunk"), "{stderr}");
    let before = foamproto::Recording::from_bytes(&bytes[..chunk.chunk_start_offset as usize]).unwrap();
    assert_eq!(r["read"]["messages"].as_u64().unwrap() as usize, before.messages.len());
    let last = r["read"]["last_iteration"].as_u64().unwrap() as u32;
    check_report_prefix(&r, &s, 20, last);
    // A flipped bit in the summary: all messages, the same numbers, but an incomplete file.
    let start = summary.chunk_indexes.last().map(|c| c.chunk_start_offset + c.chunk_length).unwrap() as usize;
    let mut damaged = bytes.clone();
    let at = bytes.len() - 20;
    assert!(at > start);
    damaged[at] ^= 0x01;
    std::fs::write(&path, &damaged).unwrap();
    let out = foamreplay().args(["stats", path.to_str().unwrap(), "--json"]).output().unwrap();
    let (stdout, stderr) = text(&out);
    let mut r: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!((&r["read"]["complete"], &r["read"]["all_messages"]), (&Value::Bool(false), &Value::Bool(true)));
    let all = full["read"]["messages"].as_u64().unwrap();
    assert!(stderr.contains(&format!("all {all} messages read")) && stderr.contains("summary"), "{stderr}");
    assert!(!stderr.contains("read only"), "{stderr}");
    let mut expected = full.clone();
    r.as_object_mut().unwrap().remove("read");
    expected.as_object_mut().unwrap().remove("read");
    r["file"] = Value::Null;
    expected["file"] = Value::Null;
    assert_eq!(r, expected, "the numbers differ from the undamaged file's");
}

/// The table reads as plain decimals (no `4.987865e0`), integers as integers; the scene's
/// transient is reported beside the recorded one when a shortened run used less.
#[test]
fn stats_prints_plain_numbers_and_the_scenes_transient() {
    let mut s = synthetic(300, 150, 10);
    s.run.scene_toml = "[run]\niterations = 1500\ntransient = 600\n".into();
    let dir = scratch("stats-plain");
    let path = dir.join("run.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let r = json(&["stats", path.to_str().unwrap(), "--json"]);
    assert_eq!(r["transient_scene"], 600);
    assert_eq!(r["transient_recorded"], 150);
    assert_eq!(r["transient"], 150);
    assert!(r["note"].as_str().unwrap().contains("the scene asks for a transient of 600"), "{}", r["note"]);
    let out = foamreplay().args(["stats", path.to_str().unwrap()]).output().unwrap();
    let (table, _) = text(&out);
    assert!(out.status.success());
    assert!(table.contains("transient: 150 (the scene's: 600)"), "{table}");
    // Scientific notation only below 1e-4 (residuals, near-zero means): never `4.987865e0`.
    for line in table.lines() {
        assert!(!line.contains("e0"), "not plain: {line}");
    }
    let drag = table.lines().find(|l| l.starts_with("drag ")).unwrap();
    assert!(drag.split_whitespace().nth(1).unwrap().parse::<f64>().is_ok_and(|_| !drag.contains('e')), "{drag}");
    let newton = table.lines().find(|l| l.trim_start().starts_with("Newton steps")).unwrap();
    let fields: Vec<&str> = newton.split_whitespace().collect();
    assert!(fields[2..].iter().all(|v| v.parse::<u32>().is_ok()), "integers: {newton}");
}

/// A drag still rising after the transient is caught; the synthetic run's saw-tooth is steady.
#[test]
fn stats_warns_when_the_drag_still_drifts() {
    let dir = scratch("stats-drift");
    for (name, ramp) in [("steady", 0.0), ("rising", 1e-3)] {
        let mut s = synthetic(400, 100, 50);
        for f in &mut s.forces {
            f.drag += ramp * f.iteration as f64;
        }
        let path = dir.join(format!("{name}.mcap"));
        std::fs::write(&path, write_mcap(&s)).unwrap();
        let out = foamreplay().args(["stats", path.to_str().unwrap(), "--json"]).output().unwrap();
        let (stdout, stderr) = text(&out);
        assert!(out.status.success(), "{stderr}");
        let r: Value = serde_json::from_str(&stdout).unwrap();
        let st = &r["stationarity"];
        assert_eq!(st["quantity"], "drag");
        assert_eq!(st["block_iterations"], 30, "300 averaged iterations in 10 blocks");
        if ramp > 0.0 {
            // The ramp adds 1e-3 per iteration: over the 270 iterations between the first and
            // last block's middles, 0.27 on top of the saw-tooth's own (small) trend.
            assert_eq!(st["steady"], false, "{st}");
            assert!(
                (st["drift"].as_f64().unwrap() - 0.27).abs() < 3.0 * st["drift_stderr"].as_f64().unwrap() + 0.02,
                "{st}"
            );
            assert!(stderr.contains("warning: the drag still drifts"), "{stderr}");
        } else {
            assert_eq!(st["steady"], true, "{st}");
            assert!(!stderr.contains("drifts"), "{stderr}");
        }
    }
}

/// `shot` takes a headless screenshot at the iteration asked for, also while another process
/// listens on rerun's default port; `view --iteration` leaves out what comes after it.
#[test]
fn shot_and_view_stop_at_the_iteration_asked_for() {
    let s = synthetic(30, 5, 3);
    let dir = scratch("shot");
    let path = dir.join("run.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let rrd = dir.join("run.rrd");
    let out = foamreplay()
        .args(["view", path.to_str().unwrap(), "--iteration", "13", "--save", rrd.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = text(&out).1;
    assert!(out.status.success(), "{stderr}");
    // Frames every 3 iterations: 0, 3, ..., 12 (5 of them) up to iteration 13.
    assert!(stderr.contains("sent 5 frames, 14 force and 14 solver messages"), "{stderr}");
    let bad = foamreplay().args(["shot", path.to_str().unwrap(), "--size", "10x10"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(text(&bad).1.contains("from 100 to 8000"), "{}", text(&bad).1);
    if !require("the rerun CLI (pip install rerun-sdk==0.36.3)", runs("rerun", &["--version"])) {
        return;
    }
    let png = dir.join("shot.png");
    // Something on port 9876 (here a listener that never answers, as a busy viewer): a viewer
    // started on that port would hand it the recording and take no screenshot. If the port
    // cannot be bound, another process holds it already, which is the same case.
    let _default_port = std::net::TcpListener::bind("127.0.0.1:9876");
    let out = foamreplay()
        .args(["shot", path.to_str().unwrap(), "--iteration", "13", "-o", png.to_str().unwrap(), "--size", "640x400"])
        .output()
        .unwrap();
    let stderr = text(&out).1;
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("shot iteration 12"), "{stderr}");
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let info = decoder.read_info().unwrap().info().clone();
    // The viewer may render at twice the window size (a HiDPI scale factor).
    assert!(info.width >= 640 && info.height >= 400, "{}x{}", info.width, info.height);
    let again = foamreplay().args(["shot", path.to_str().unwrap(), "-o", png.to_str().unwrap()]).output().unwrap();
    assert_eq!(again.status.code(), Some(1));
    assert!(text(&again).1.contains("--force"));
}
