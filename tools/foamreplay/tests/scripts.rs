//! The map scripts of `tools/analysis` (`fig6.py`, the paper's figure 6, and `fieldmap.py`) on a
//! real recording of the small scene: each figure is written and not blank, has its axes, legend,
//! colour bar and the obstacle's exact outline, and shows, box by box, the numbers `foamreplay
//! field` computes from the same recording on the same grid. Without Python and the analysis
//! requirements (or foamflow) the tests skip with a notice, and fail under CI=true.

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use common::recorded::*;
use common::*;
use foamreplay::series::{McapFile, Series, for_each_frame};
use serde_json::Value;

/// A CSV of `x,y,...` rows: the columns by name, empty cells as `None`.
fn read_csv(path: &Path) -> BTreeMap<String, Vec<Option<f64>>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let names: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let mut columns: BTreeMap<String, Vec<Option<f64>>> = names.iter().map(|n| (n.clone(), Vec::new())).collect();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), names.len(), "{}: {line}", path.display());
        for (name, cell) in names.iter().zip(cells) {
            columns.get_mut(name).unwrap().push((!cell.is_empty()).then(|| cell.parse().unwrap()));
        }
    }
    columns
}

/// The largest |value| of a column (1 if none), the scale of its round-off.
fn scale(column: &[Option<f64>]) -> f64 {
    let m = column.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    if m > 0.0 { m } else { 1.0 }
}

/// Python and Rust average the same recorded doubles with the same formulas, in another order
/// (and the pressure's box areas by Green's theorem over the polygons' edges instead of
/// clipping the polygons, both exact for the same polygons): they differ by round-off, a few
/// 1e-16 of the column's largest value per term summed. 1e-9 of it leaves room for the sums over
/// thousands of samples and fails at any difference of definition.
const TOLERANCE: f64 = 1e-9;

fn assert_columns_equal(what: &str, ours: &[Option<f64>], theirs: &[Option<f64>]) {
    assert_eq!(ours.len(), theirs.len(), "{what}: number of boxes");
    let s = scale(theirs);
    for (k, (a, b)) in ours.iter().zip(theirs).enumerate() {
        match (a, b) {
            (Some(a), Some(b)) => {
                assert!((a - b).abs() <= TOLERANCE * s, "{what}, box {k}: {a} (Python) against {b} (foamreplay)")
            }
            (None, None) => {}
            _ => panic!("{what}, box {k}: {a:?} (Python) against {b:?} (foamreplay): data in one only"),
        }
    }
}

struct Drawn {
    /// The map's axes and the colour bar's, from `--describe`.
    map: Value,
    bar: Value,
    /// The script's `--csv` and foamreplay's CSV.
    csv: BTreeMap<String, Vec<Option<f64>>>,
    reference: BTreeMap<String, Vec<Option<f64>>>,
}

/// Runs `foamreplay field -q QUANTITY [OPTIONS] --nx nx` (`rust`: the quantity and its options)
/// and the script with `args` on the small recording.
fn draw(name: &str, script: &str, args: &[&str], rust: &[&str], nx: usize) -> Option<Drawn> {
    draw_of(small()?, name, script, args, rust, nx)
}

fn draw_of(rec: &Recorded, name: &str, script: &str, args: &[&str], rust: &[&str], nx: usize) -> Option<Drawn> {
    if !python_ready() {
        return None;
    }
    let dir = scratch("scripts");
    let prefix = dir.join(format!("{name}-foamreplay"));
    let nx = nx.to_string();
    let out = foamreplay()
        .args(["field", rec.mcap.to_str().unwrap(), "-q"])
        .args(rust)
        .args(["--nx", &nx, "--force"])
        .args(["-o", prefix.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "foamreplay field: {}", text(&out).1);
    let (png, json, csv) =
        (dir.join(format!("{name}.png")), dir.join(format!("{name}.json")), dir.join(format!("{name}.csv")));
    let out = Command::new("python3")
        .arg(repo_root().join("tools/analysis").join(script))
        .arg(&rec.mcap)
        .args(args)
        .args(["--nx", &nx, "-o", png.to_str().unwrap(), "--describe", json.to_str().unwrap()])
        .args(["--csv", csv.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{script}: {}", text(&out).1);
    // Written and not blank: a picture of many colours (the map's and the colour bar's).
    let (w, h, px) = decode_png(&png);
    assert!(w > 600 && h > 400, "{script}: {w} x {h}");
    let colours: std::collections::HashSet<[u8; 3]> = px.iter().copied().collect();
    assert!(colours.len() > 50, "{script}: only {} colours, a blank figure", colours.len());
    let d: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let axes = d["axes"].as_array().unwrap();
    let map = axes.iter().find(|a| a["colorbar"] == false).expect("the map's axes").clone();
    let bar = axes.iter().find(|a| a["colorbar"] == true).expect("a colour bar").clone();
    Some(Drawn { map, bar, csv: read_csv(&csv), reference: read_csv(&prefix.with_extension("csv")) })
}

/// The scene's transient and last iteration, and how many frames the recording has from an
/// iteration on, from the recording itself.
fn window(from: u32) -> (u32, u32, usize) {
    let rec = small().unwrap();
    let file = McapFile::open(&rec.mcap).unwrap();
    let series = Series::read(&file).unwrap();
    let mut frames = 0;
    for_each_frame(&file, |f| {
        frames += usize::from(f.iteration >= from);
        Ok(())
    })
    .unwrap();
    (series.run().transient, series.solver.last().unwrap().iteration, frames)
}

/// Axes in the scene's length unit, the title naming the scene and the averaging window, the
/// legend, the colour bar's unit, the obstacle's outline (the recorded circle: every point at
/// its radius from its centre, closed, no gap wider than 0.01 rad), and the boxes' edges on
/// foamreplay's grid.
fn check_layout(d: &Drawn, window: &str, unit: &str) {
    let m = &d.map;
    assert!(m["xlabel"].as_str().unwrap().starts_with("x (scene length unit L"), "{}", m["xlabel"]);
    assert!(m["ylabel"].as_str().unwrap().starts_with("y (scene length unit L"), "{}", m["ylabel"]);
    let title = m["title"].as_str().unwrap();
    assert!(title.contains("small-flow.toml: ") && title.contains(window), "{title} lacks {window}");
    let legend: Vec<&str> = m["legend"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(legend.contains(&"obstacle (exact outline)") && legend.contains(&"walls"), "{legend:?}");
    assert_eq!(d.bar["ylabel"], unit);

    let rec = small().unwrap();
    let series = Series::read(&McapFile::open(&rec.mcap).unwrap()).unwrap();
    let obstacle = series.run().obstacle.clone().unwrap();
    let Some(foamproto::v1::outline_piece::Piece::Arc(arc)) = obstacle.outline[0].piece else {
        panic!("the small scene's obstacle is a circle")
    };
    let centre = arc.centre.unwrap();
    let line = &m["lines"]["obstacle (exact outline)"];
    let (xs, ys) = (line["x"].as_array().unwrap(), line["y"].as_array().unwrap());
    let points: Vec<[f64; 2]> = xs.iter().zip(ys).map(|(x, y)| [x.as_f64().unwrap(), y.as_f64().unwrap()]).collect();
    assert_eq!(points.first(), points.last(), "a closed outline");
    for p in &points {
        let r = (p[0] - centre.x).hypot(p[1] - centre.y);
        assert!(
            (r - arc.radius).abs() < 1e-12 * arc.radius,
            "an outline point at {r} from the centre, not {}",
            arc.radius
        );
    }
    let mut angles: Vec<f64> = points.iter().map(|p| (p[1] - centre.y).atan2(p[0] - centre.x)).collect();
    angles.sort_by(f64::total_cmp);
    let gap = angles
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(angles[0] + std::f64::consts::TAU - angles[angles.len() - 1], f64::max);
    assert!(gap < 0.01, "the outline has a gap of {gap} rad");

    // The boxes' edges: foamreplay's box centres half a box in.
    let mesh = &m["meshes"][0];
    let (x_edges, y_edges) = (mesh["x_edges"].as_array().unwrap(), mesh["y_edges"].as_array().unwrap());
    let (nx, ny) = (x_edges.len() - 1, y_edges.len() - 1);
    assert_eq!(nx * ny, d.reference["x"].len());
    for k in [0, nx * ny - 1] {
        let (i, j) = (k % nx, k / nx);
        let x = 0.5 * (x_edges[i].as_f64().unwrap() + x_edges[i + 1].as_f64().unwrap());
        let y = 0.5 * (y_edges[j].as_f64().unwrap() + y_edges[j + 1].as_f64().unwrap());
        assert!((x - d.reference["x"][k].unwrap()).abs() < 1e-12 && (y - d.reference["y"][k].unwrap()).abs() < 1e-12);
    }
}

/// The coloured boxes of the figure, in box order (rows from the bottom, x fastest).
fn shown(d: &Drawn) -> Vec<Option<f64>> {
    d.map["meshes"][0]["values"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|row| row.as_array().unwrap().iter().map(|v| v.as_f64()))
        .collect()
}

/// The script's CSV has foamreplay's columns, each equal box by box; the figure colours
/// `column` of every box with at least `min_count` in `count` (all boxes without a count).
fn check_data(d: &Drawn, column: &str, count: Option<(&str, f64)>) {
    assert_eq!(d.csv.keys().collect::<Vec<_>>(), d.reference.keys().collect::<Vec<_>>(), "foamreplay's columns");
    for (name, theirs) in &d.reference {
        assert_columns_equal(name, &d.csv[name], theirs);
    }
    let expected: Vec<Option<f64>> = (0..d.reference[column].len())
        .map(|k| match count {
            Some((c, min)) if d.reference[c][k].is_none_or(|n| n < min) => None,
            _ => d.reference[column][k],
        })
        .collect();
    assert!(expected.iter().flatten().count() > expected.len() / 2, "most boxes have data");
    assert_columns_equal(&format!("the figure's {column}"), &shown(d), &expected);
}

#[test]
fn fig6_is_the_averaged_pressure_field_of_foamreplay() {
    let Some(d) = draw("fig6", "fig6.py", &[], &["pressure"], 40) else { return };
    let (transient, last, _) = window(0);
    let frames = window(transient + 1).2;
    check_layout(&d, &format!("iterations {}-{last} averaged ({frames} frames", transient + 1), "gamma/L");
    check_data(&d, "pressure", None);
    // Diverging colours centred on zero, as the paper's figure 6.
    let clim = d.map["meshes"][0]["clim"].as_array().unwrap();
    assert_eq!(clim[0].as_f64().unwrap(), -clim[1].as_f64().unwrap());
    let top = clim[1].as_f64().unwrap();
    assert!(
        close(top, scale(&d.reference["pressure"]), TOLERANCE),
        "the colours saturate at {top}, not at the largest |p|"
    );
}

/// Across a periodic channel the bubbles that cross y = width are one polygon at their cycle's
/// offset, their images reach into the cell from below: the box areas count the periods.
#[test]
fn fig6_of_a_periodic_channel_is_foamreplays_too() {
    let scene = small_scene().replace("y_boundary = \"walls\"", "y_boundary = \"periodic\"");
    assert!(scene.contains("periodic"));
    let Some(rec) = record("small-flow-periodic", &scene) else { return };
    let Some(d) = draw_of(&rec, "fig6-periodic", "fig6.py", &[], &["pressure"], 40) else { return };
    check_data(&d, "pressure", None);
    let legend: Vec<&str> = d.map["legend"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(legend, ["obstacle (exact outline)"], "no walls in a periodic channel");
    // The foam covers the channel but the obstacle, over the run: the coverage adds up to it.
    let series = Series::read(&McapFile::open(&rec.mcap).unwrap()).unwrap();
    let domain = series.run().domain.unwrap();
    let cell = domain.length * domain.width;
    let covered: f64 = d.csv["coverage"].iter().flatten().sum::<f64>() * cell / d.csv["coverage"].len() as f64;
    let foam = cell - series.run().obstacle.as_ref().unwrap().area;
    // 1e-4: the obstacle's sampled outline (1024 chords) against its exact area, about 6e-6.
    assert!((covered - foam).abs() < 1e-4 * foam, "foam area {covered} against {foam}");
}

#[test]
fn velocity_map_has_foamreplays_velocities_and_arrows() {
    let Some(d) = draw("velocity", "fieldmap.py", &["-q", "velocity"], &["velocity"], 10) else { return };
    let (transient, last, _) = window(0);
    let pairs = window(transient).2 - 1;
    check_layout(&d, &format!("iterations {transient}-{last} averaged ({pairs} frame pairs"), "|v| / V");
    // Boxes with fewer samples than half the frame pairs are drawn as no data, as foamreplay's.
    check_data(&d, "speed_over_mean_flow", Some(("samples", 0.5 * pairs as f64)));
    // An arrow at every coloured box, the box's velocity.
    let arrows = &d.map["arrows"][0];
    let coloured = shown(&d).iter().flatten().count();
    for (component, column) in [("u", "vx"), ("v", "vy")] {
        let drawn: Vec<Option<f64>> = arrows[component].as_array().unwrap().iter().map(|x| x.as_f64()).collect();
        assert_eq!(drawn.len(), coloured, "an arrow per coloured box");
        let boxes = d.reference[column].iter().zip(&d.reference["samples"]);
        let reference: Vec<Option<f64>> =
            boxes.filter(|(_, n)| n.is_some_and(|n| n >= 0.5 * pairs as f64)).map(|(v, _)| *v).collect();
        assert_columns_equal(&format!("the arrows' {column}"), &drawn, &reference);
    }
}

/// Both rest textures: the isotropic one (the default, given to neither tool) and each row's.
#[test]
fn strain_map_has_foamreplays_texture_and_elastic_strain() {
    for (name, rest) in [("strain", &[][..]), ("strain-rows", &["--rest", "rows"][..])] {
        let script = [&["-q", "strain"][..], rest].concat();
        let Some(d) = draw(name, "fieldmap.py", &script, &[&["texture"][..], rest].concat(), 10) else { return };
        let (transient, last, _) = window(0);
        let frames = window(transient + 1).2;
        check_layout(
            &d,
            &format!("iterations {}-{last} averaged ({frames} frames", transient + 1),
            "shear strain |U dev| (1)",
        );
        check_data(&d, "u_shear", Some(("links", 0.5 * frames as f64)));
        assert_eq!(
            d.map["ellipses"][0]["count"].as_u64().unwrap() as usize,
            shown(&d).iter().flatten().count(),
            "an ellipse per coloured box"
        );
        let rest_links = &d.reference["rest_links"];
        let distinct: std::collections::BTreeSet<u64> = rest_links.iter().flatten().map(|&n| n as u64).collect();
        // Isotropic: every box names all the first frame's links; by rows, each its row's.
        assert_eq!(distinct.len() == 1, rest.is_empty(), "{name}: rest links {distinct:?}");
    }
}

#[test]
fn t1_map_has_foamreplays_t1_density() {
    let Some(d) = draw("t1", "fieldmap.py", &["-q", "t1"], &["t1"], 10) else { return };
    let (transient, last, _) = window(0);
    check_layout(
        &d,
        &format!("iterations {}-{last} averaged ({} iterations", transient + 1, last - transient),
        "T1s / L^4",
    );
    check_data(&d, "t1_density", None);
    let t1s: f64 = d.reference["t1"].iter().flatten().sum();
    assert!(t1s > 0.0, "the small run has T1s after its transient");
    // The obstacle cuts some boxes: their densities are over the foam area the two tools agree on.
    let fractions = d.reference["foam_fraction"].iter().flatten();
    assert!(fractions.clone().any(|&f| f > 0.0 && f < 1.0), "no box is cut by the small run's obstacle");
}

#[test]
fn scripts_refuse_bad_input_with_a_clear_error() {
    if !python_ready() {
        return;
    }
    let dir = scratch("scripts-bad");
    let garbage = dir.join("garbage.mcap");
    std::fs::write(&garbage, b"not an mcap file at all").unwrap();
    let script = |name: &str| repo_root().join("tools/analysis").join(name);
    let out = Command::new("python3").arg(script("fig6.py")).arg(garbage).output().unwrap();
    let err = text(&out).1;
    assert!(!out.status.success() && err.contains("error:") && err.contains("garbage.mcap"), "{err}");
    assert!(!err.contains("Traceback"), "{err}");
    let Some(rec) = small() else { return };
    let png = dir.join("bad.png");
    let out = Command::new("python3")
        .arg(script("fieldmap.py"))
        .arg(&rec.mcap)
        .args(["-q", "velocity", "--nx", "0", "-o", png.to_str().unwrap()])
        .output()
        .unwrap();
    let err = text(&out).1;
    assert!(!out.status.success() && err.contains("--nx must be between 1 and 10000 (got 0)"), "{err}");
    assert!(!png.exists(), "no figure for bad options");
}

/// A hand computation, independent of foamreplay: two bubbles split by straight films at x = 0
/// and x = 0.5, of pressures -0.1 and +0.1 (mean 0), give -0.1 in every box of x < 0.5 and +0.1
/// in every box of x > 0.5 (an area-weighted mean of one bubble), and a box the film cuts in
/// half gives 0. A frame whose arrays do not match is an error naming the frame.
#[test]
fn fig6_of_two_bubbles_is_their_pressures_and_bad_frames_are_errors() {
    if !python_ready() {
        return;
    }
    let dir = scratch("scripts-two-bubbles");
    let mut s = synthetic(20, 10, 1);
    for f in &mut s.frames {
        let (network, bubbles) = two_bubbles(0.0, [-0.1, 0.1]);
        (f.network, f.bubbles) = (Some(network), Some(bubbles));
    }
    let mcap = dir.join("two.mcap");
    std::fs::write(&mcap, write_mcap(&s)).unwrap();
    let csv = dir.join("two.csv");
    let script = repo_root().join("tools/analysis/fig6.py");
    // 5 boxes along: box 2 ([0.4, 0.6]) is cut in half by the film at x = 0.5.
    let out = Command::new("python3")
        .arg(script)
        .arg(mcap)
        .args(["--nx", "5", "-o", dir.join("two.png").to_str().unwrap(), "--csv", csv.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "fig6.py: {}", text(&out).1);
    let columns = read_csv(&csv);
    assert_eq!(columns["pressure"].len(), 25);
    for (k, (p, c)) in columns["pressure"].iter().zip(&columns["coverage"]).enumerate() {
        let expected = [-0.1, -0.1, 0.0, 0.1, 0.1][k % 5];
        // Round-off of the areas (each box 0.04) and of the pressures: 1e-15 of 0.1 and more.
        assert!((p.unwrap() - expected).abs() < 1e-14, "box {k}: {p:?}, not {expected}");
        assert!((c.unwrap() - 1.0).abs() < 1e-14, "box {k} is covered in full: {c:?}");
    }

    // A frame with one centroid too few.
    s.frames[15].bubbles.as_mut().unwrap().centroid_y.pop();
    let bad = dir.join("bad.mcap");
    std::fs::write(&bad, write_mcap(&s)).unwrap();
    let out = Command::new("python3")
        .arg(repo_root().join("tools/analysis/fieldmap.py"))
        .arg(bad)
        .args(["-q", "velocity", "-o", dir.join("bad.png").to_str().unwrap()])
        .output()
        .unwrap();
    let err = text(&out).1;
    assert!(!out.status.success() && err.contains("bad.mcap") && err.contains("frame of iteration 15"), "{err}");
    assert!(err.contains("2 centroids (x) and 1 (y) for 2 bubble ids") && !err.contains("Traceback"), "{err}");
}
