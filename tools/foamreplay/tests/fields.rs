//! `foamreplay field` of every quantity against hand computations on synthetic recordings: a
//! rigid translation has a uniform velocity, a uniformly deformed triangular lattice a known
//! texture and strain, events placed at box centres a known T1 density, bubbles of known side
//! numbers a known side map; and the picture has its axes, colour bar, title and obstacle.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use foamproto::v1::*;

/// A frame of point-like bubbles: ids, centroids and the neighbour pairs (as films). Enough for
/// the velocity and the texture, which read only the centroids, ids and films' bubbles.
fn lattice_frame(iteration: u32, bubbles: &[(u64, [f64; 2])], links: &[(usize, usize)]) -> Frame {
    let n = bubbles.len();
    let network = Network {
        vertex_x: vec![0.0],
        vertex_y: vec![0.0],
        vertex_kind: vec![0],
        film_start: vec![0; links.len()],
        film_end: vec![0; links.len()],
        film_shift_x: vec![0; links.len()],
        film_shift_y: vec![0; links.len()],
        film_phi: vec![0.0; links.len()],
        film_left: links.iter().map(|l| l.0 as u32).collect(),
        film_right: links.iter().map(|l| l.1 as u32).collect(),
        bubble_id: bubbles.iter().map(|b| b.0).collect(),
        bubble_target_area: vec![0.01; n],
        bubble_side_count: vec![0; n],
        ..Network::default()
    };
    let b = Bubbles {
        area: vec![0.01; n],
        pressure: vec![0.0; n],
        centroid_x: bubbles.iter().map(|b| b.1[0]).collect(),
        centroid_y: bubbles.iter().map(|b| b.1[1]).collect(),
        sides: vec![6; n],
    };
    Frame { iteration, network: Some(network), bubbles: Some(b), energy: 0.0, seam_periods: vec![] }
}

/// The synthetic run's messages with `frames` instead of its own, in a `length x width` domain.
fn with_frames(iterations: u32, transient: u32, frames: Vec<Frame>, domain: Domain) -> Synthetic {
    let mut s = synthetic(iterations, transient, 1);
    s.frames = frames;
    s.run.domain = Some(domain);
    s
}

fn write(name: &str, s: &Synthetic) -> (PathBuf, PathBuf) {
    let dir = scratch(name);
    let path = dir.join("run.mcap");
    std::fs::write(&path, write_mcap(s)).unwrap();
    (path, dir.join("out"))
}

/// Runs `field` and returns the CSV's header and rows (`NaN` for empty values) and stderr.
fn run_field(path: &Path, prefix: &Path, args: &[&str]) -> (Vec<String>, Vec<Vec<f64>>, String) {
    let out = foamreplay()
        .args(["field", path.to_str().unwrap(), "--force", "-o", prefix.to_str().unwrap()])
        .args(args)
        .output()
        .unwrap();
    let stderr = text(&out).1;
    assert!(out.status.success(), "{args:?}: {stderr}");
    let csv = std::fs::read_to_string(format!("{}.csv", prefix.display())).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| if v.is_empty() { f64::NAN } else { v.parse().unwrap() }).collect())
        .collect();
    assert!(Path::new(&format!("{}.png", prefix.display())).exists());
    (header, rows, stderr)
}

fn column(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

#[test]
fn a_rigid_translation_has_a_uniform_velocity() {
    // 10 x 10 bubbles 0.1 apart in a 1 x 1 channel periodic in both directions, moved by
    // d = (0.013, 0.004) between frames 2 iterations apart with area_step 5e-4: v = d / (2 *
    // 5e-4) = (13, 4) per unit pushed area in every box; the bubbles cross both periodic
    // boundaries, and every other frame lists them in reverse order (matched by id).
    let d = [0.013, 0.004];
    let mut frames = Vec::new();
    for k in 0..=20u32 {
        let mut bubbles: Vec<(u64, [f64; 2])> = (0..100)
            .map(|b| {
                let p =
                    [0.05 + 0.1 * (b % 10) as f64 + k as f64 * d[0], 0.05 + 0.1 * (b / 10) as f64 + k as f64 * d[1]];
                (1000 + b as u64, [p[0].rem_euclid(1.0), p[1].rem_euclid(1.0)])
            })
            .collect();
        if k % 2 == 1 {
            bubbles.reverse();
        }
        frames.push(lattice_frame(2 * k, &bubbles, &[]));
    }
    let s = with_frames(40, 10, frames, Domain { length: 1.0, width: 1.0, periodic_y: true });
    let (path, prefix) = write("velocity", &s);
    let (h, rows, stderr) = run_field(&path, &prefix, &["-q", "velocity", "--nx", "5"]);
    assert_eq!(rows.len(), 25);
    let (vx, vy, speed, n) =
        (column(&h, "vx"), column(&h, "vy"), column(&h, "speed_over_mean_flow"), column(&h, "samples"));
    // Round-off: positions wrapped near 1 carry about 1e-16, divided by the pushed area 1e-3.
    for r in &rows {
        assert!((r[vx] - 13.0).abs() < 1e-9 && (r[vy] - 4.0).abs() < 1e-9, "{r:?}");
        // The mean flow is 1 / width = 1.
        assert!((r[speed] - 185f64.sqrt()).abs() < 1e-9, "{r:?}");
    }
    // Frames 10, 12, ..., 40 after the transient: 15 pairs of 100 bubbles.
    assert_eq!(rows.iter().map(|r| r[n]).sum::<f64>(), 1500.0);
    assert!(stderr.contains("(15 frame pairs, transient 10)"), "{stderr}");
}

/// The points of a triangular lattice of spacing `a` (n x n, centred on `c`) and its links: the
/// three "forward" neighbours of every point that has all three, so that each direction (0, 60
/// and 120 degrees) occurs equally often and the rest texture is exactly a^2 / 2 I.
fn triangular(n: usize, a: f64, c: [f64; 2]) -> (Vec<[f64; 2]>, Vec<(usize, usize)>) {
    let h = a * 3f64.sqrt() / 2.0;
    let at = |i: usize, j: usize| {
        [
            c[0] + a * (i as f64 - n as f64 / 2.0) + 0.5 * a * j as f64 - 0.25 * a * n as f64,
            c[1] + h * (j as f64 - n as f64 / 2.0),
        ]
    };
    let points = (0..n * n).map(|k| at(k % n, k / n)).collect();
    let mut links = Vec::new();
    for j in 0..n - 1 {
        for i in 1..n - 1 {
            let k = j * n + i;
            links.extend([(k, k + 1), (k, k + n), (k, k + n - 1)]);
        }
    }
    (points, links)
}

/// The texture and strain of the lattice deformed by `f` (about its centre) after a rest frame.
fn deformed_texture(name: &str, f: [[f64; 2]; 2]) -> (Vec<String>, Vec<f64>) {
    let (a, c) = (0.1, [5.0, 5.0]);
    let (points, links) = triangular(20, a, c);
    let frames = (0..=4u32)
        .map(|k| {
            let bubbles: Vec<(u64, [f64; 2])> = points
                .iter()
                .enumerate()
                .map(|(b, p)| {
                    let (x, y) = (p[0] - c[0], p[1] - c[1]);
                    let q = if k == 0 { [x, y] } else { [f[0][0] * x + f[0][1] * y, f[1][0] * x + f[1][1] * y] };
                    (b as u64, [c[0] + q[0], c[1] + q[1]])
                })
                .collect();
            lattice_frame(k * 5, &bubbles, &links)
        })
        .collect();
    let s = with_frames(20, 0, frames, Domain { length: 10.0, width: 10.0, periodic_y: false });
    let (path, prefix) = write(name, &s);
    let (h, rows, _) = run_field(&path, &prefix, &["-q", "texture", "--nx", "1", "--ny", "1", "--pixels", "64"]);
    assert_eq!(rows.len(), 1);
    (h, rows[0].clone())
}

// Tolerance of the texture tests: 1e-12, the round-off of averaging 1026 links a frame over 4
// frames and of the closed-form eigen decomposition.
const TEXTURE_TOL: f64 = 1e-12;

#[test]
fn a_stretched_lattice_has_strain_plus_minus_epsilon() {
    // F = diag(e^eps, e^-eps): M = a^2/2 diag(e^2eps, e^-2eps), M0 = a^2/2 I, U = diag(eps, -eps).
    let eps: f64 = 0.1;
    let (h, r) = deformed_texture("texture-stretch", [[eps.exp(), 0.0], [0.0, (-eps).exp()]]);
    let m0 = 0.1f64 * 0.1 / 2.0;
    let get = |n: &str| r[column(&h, n)];
    assert_eq!(get("links"), 4.0 * 18.0 * 19.0 * 3.0);
    assert!((get("m_xx") - m0 * (2.0 * eps).exp()).abs() < TEXTURE_TOL, "{r:?}");
    assert!((get("m_yy") - m0 * (-2.0 * eps).exp()).abs() < TEXTURE_TOL, "{r:?}");
    assert!(get("m_xy").abs() < TEXTURE_TOL, "{r:?}");
    assert!((get("u_xx") - eps).abs() < TEXTURE_TOL && (get("u_yy") + eps).abs() < TEXTURE_TOL, "{r:?}");
    assert!(get("u_xy").abs() < TEXTURE_TOL && (get("u_shear") - eps).abs() < TEXTURE_TOL, "{r:?}");
}

#[test]
fn a_sheared_lattice_has_the_strain_of_simple_shear() {
    // F = [[1, g], [0, 1]]: F F^T has eigenvalues e^(+-2s) with sinh s = g / 2, so U = log(F F^T)
    // / 2 = s [[tanh s, 1 / cosh s], [1 / cosh s, -tanh s]], and M = a^2/2 F F^T.
    let g: f64 = 0.3;
    let (h, r) = deformed_texture("texture-shear", [[1.0, g], [0.0, 1.0]]);
    let s = (g / 2.0).asinh();
    let m0 = 0.1f64 * 0.1 / 2.0;
    let get = |n: &str| r[column(&h, n)];
    assert!((get("m_xx") - m0 * (1.0 + g * g)).abs() < TEXTURE_TOL, "{r:?}");
    assert!((get("m_xy") - m0 * g).abs() < TEXTURE_TOL && (get("m_yy") - m0).abs() < TEXTURE_TOL, "{r:?}");
    assert!((get("u_xx") - s * s.tanh()).abs() < TEXTURE_TOL, "{r:?}");
    assert!((get("u_yy") + s * s.tanh()).abs() < TEXTURE_TOL, "{r:?}");
    assert!((get("u_xy") - s / s.cosh()).abs() < TEXTURE_TOL, "{r:?}");
    assert!((get("u_shear") - s).abs() < TEXTURE_TOL, "{r:?}");
}

/// `--rest rows`: each row of boxes is measured against its own rest texture. Two lattices, one
/// in each half of the channel: the bottom one stretched by diag(e^eps, e^-eps) already at rest
/// and unchanged after, the top one isotropic at rest and stretched after. Against each row's
/// rest the bottom row has no strain and the top one U = diag(eps, -eps); against the one
/// isotropic rest texture the bottom row would show strain too.
#[test]
fn each_row_has_its_own_rest_texture_with_rest_rows() {
    let (a, eps) = (0.1, 0.1f64);
    let stretch = [eps.exp(), (-eps).exp()];
    let (bottom, bottom_links) = triangular(20, a, [5.0, 2.5]);
    let (top, top_links) = triangular(20, a, [5.0, 7.5]);
    let n = bottom.len();
    let links: Vec<(usize, usize)> =
        bottom_links.iter().copied().chain(top_links.iter().map(|&(i, j)| (i + n, j + n))).collect();
    let place = |p: &[f64; 2], c: [f64; 2], f: [f64; 2]| [c[0] + f[0] * (p[0] - c[0]), c[1] + f[1] * (p[1] - c[1])];
    let frames = (0..=4u32)
        .map(|k| {
            let top_f = if k == 0 { [1.0, 1.0] } else { stretch };
            let bubbles: Vec<(u64, [f64; 2])> = (bottom.iter().map(|p| place(p, [5.0, 2.5], stretch)))
                .chain(top.iter().map(|p| place(p, [5.0, 7.5], top_f)))
                .enumerate()
                .map(|(b, p)| (b as u64, p))
                .collect();
            lattice_frame(k * 5, &bubbles, &links)
        })
        .collect();
    let s = with_frames(20, 0, frames, Domain { length: 10.0, width: 10.0, periodic_y: false });
    let (path, prefix) = write("texture-rest-rows", &s);
    let args = ["-q", "texture", "--nx", "1", "--ny", "2", "--pixels", "64"];
    let (h, rows, stderr) = run_field(&path, &prefix, &[&args[..], &["--rest", "rows"]].concat());
    assert!(stderr.contains("rest: iteration 0, per row of boxes"), "{stderr}");
    let get = |r: usize, name: &str| rows[r][column(&h, name)];
    for name in ["u_xx", "u_xy", "u_yy", "u_shear"] {
        assert!(get(0, name).abs() < TEXTURE_TOL, "bottom row {name}: {:?}", rows[0]);
    }
    assert!((get(1, "u_xx") - eps).abs() < TEXTURE_TOL && (get(1, "u_yy") + eps).abs() < TEXTURE_TOL, "{:?}", rows[1]);
    assert!(get(1, "u_xy").abs() < TEXTURE_TOL && (get(1, "u_shear") - eps).abs() < TEXTURE_TOL, "{:?}", rows[1]);
    assert_eq!((get(0, "rest_links"), get(1, "rest_links")), (1026.0, 1026.0));
    // The isotropic rest (the default) is the mean of both rows' rest textures: the bottom row,
    // unchanged since rest, shows a strain of its own.
    let (h, rows, _) = run_field(&path, &prefix, &args);
    assert!(rows[0][column(&h, "u_shear")] > 0.5 * eps, "{:?}", rows[0]);
    assert_eq!(rows[0][column(&h, "rest_links")], 2052.0);
    // --rest belongs to the texture only.
    let out =
        foamreplay().args(["field", path.to_str().unwrap(), "-q", "velocity", "--rest", "rows"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out).1.contains("--rest is the rest texture of `-q texture`'s strain, not of `-q velocity`"));
}

#[test]
fn t1_density_is_events_per_box_area_per_pushed_area() {
    // Events at box centres of a 5 x 5 grid on the 1 x 1 channel: T1 k of iteration i in box
    // (i % 5, k % 5); a foot-on event and the transient's T1s are not counted.
    let mut s = synthetic(60, 10, 2);
    let mut expected = [0usize; 25];
    for m in &mut s.events {
        for (k, e) in m.events.iter_mut().enumerate() {
            let (i, j) = (m.iteration as usize % 5, k % 5);
            e.position = Some(Vec2 { x: 0.2 * i as f64 + 0.1, y: 0.2 * j as f64 + 0.1 });
            if m.iteration > 10 {
                expected[j * 5 + i] += 1;
            }
        }
        m.events.push(TopologyEvent {
            kind: EventKind::FootOn as i32,
            position: Some(Vec2 { x: 0.1, y: 0.1 }),
            bubbles: vec![],
            boundary: 0,
        });
    }
    let total: usize = expected.iter().sum();
    assert!(
        total > 5 && expected.iter().filter(|&&n| n > 0).count() > 3,
        "the synthetic run has T1s after the transient in several boxes: {expected:?}"
    );
    let (path, prefix) = write("t1", &s);
    let (h, rows, _) = run_field(&path, &prefix, &["-q", "t1", "--nx", "5"]);
    // Pushed over iterations 11..=60: 50 * 5e-4; a box is 0.04.
    let pushed = 50.0 * 5e-4;
    for (k, r) in rows.iter().enumerate() {
        let n = expected[k] as f64;
        assert_eq!(r[column(&h, "t1")], n, "box {k}");
        assert!((r[column(&h, "t1_per_pushed_area")] - n / pushed).abs() < 1e-9 * (1.0 + n / pushed), "box {k}");
        assert!(
            (r[column(&h, "t1_density")] - n / (0.04 * pushed)).abs() < 1e-9 * (1.0 + n / 0.04 / pushed),
            "box {k}"
        );
        assert_eq!(r[column(&h, "foam_fraction")], 1.0, "box {k}: no obstacle");
    }

    // A square obstacle [0.2, 0.5]^2: box (i, j) keeps 1 - o(i) o(j) / 0.04 of its area as foam,
    // o = 0, 0.2, 0.1, 0, 0 the overlap along each axis; the density is over that foam area, and
    // box (1, 1), inside the obstacle, and any box below a quarter foam, are blank. Tolerance:
    // the polygon clipping's round-off on areas of 0.04.
    let corners = [[0.2, 0.2], [0.5, 0.2], [0.5, 0.5], [0.2, 0.5]];
    let outline = (0..4)
        .map(|k| {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let segment =
                outline_piece::Segment { from: Some(Vec2 { x: a[0], y: a[1] }), to: Some(Vec2 { x: b[0], y: b[1] }) };
            OutlinePiece { piece: Some(outline_piece::Piece::Segment(segment)) }
        })
        .collect();
    s.run.obstacle = Some(Obstacle {
        shape: "square".into(),
        outline,
        area: 0.09,
        centre: Some(Vec2 { x: 0.35, y: 0.35 }),
        perimeter: 1.2,
        ..Obstacle::default()
    });
    let (path, prefix) = write("t1-obstacle", &s);
    let (h, rows, _) = run_field(&path, &prefix, &["-q", "t1", "--nx", "5"]);
    let overlap = [0.0, 0.2, 0.1, 0.0, 0.0];
    for (k, r) in rows.iter().enumerate() {
        let (i, j, n) = (k % 5, k / 5, expected[k] as f64);
        let fraction = 1.0 - overlap[i] * overlap[j] / 0.04;
        assert!((r[column(&h, "foam_fraction")] - fraction).abs() < 1e-12, "box {k}: {r:?}");
        assert_eq!(r[column(&h, "t1")], n, "box {k}: the counts keep every event");
        let density = r[column(&h, "t1_density")];
        if fraction < 0.25 {
            assert!(density.is_nan(), "box {k}: {fraction} foam is blank, not {density}");
        } else {
            let want = n / (0.04 * fraction * pushed);
            assert!((density - want).abs() < 1e-9 * (1.0 + want), "box {k}: {density} against {want}");
        }
    }
    let cut = |k: usize| overlap[k % 5] * overlap[k / 5] > 0.0 && overlap[k % 5] * overlap[k / 5] < 0.04;
    let cut_with_t1s = (0..25).filter(|&k| expected[k] > 0 && cut(k));
    assert!(cut_with_t1s.count() > 0, "a box cut by the obstacle, not inside it, has T1s: {expected:?}");
}

#[test]
fn side_numbers_are_area_weighted_like_the_pressure() {
    // Bubble A (x < 0.5) has 4 sides, B 7: far from the curved film (|x - 0.5| > 0.05, its
    // sagitta being below 0.025) each box is all A or all B.
    let mut s = synthetic(60, 10, 2);
    for f in &mut s.frames {
        f.bubbles.as_mut().unwrap().sides = vec![4, 7];
    }
    let (path, prefix) = write("sides", &s);
    let (h, rows, _) = run_field(&path, &prefix, &["-q", "sides", "--nx", "20"]);
    let (x, sides, cov) = (0, column(&h, "sides"), column(&h, "coverage"));
    for r in &rows {
        assert!((r[cov] - 1.0).abs() < 1e-9, "{r:?}");
        if r[x] < 0.45 {
            assert!((r[sides] - 4.0).abs() < 1e-12, "{r:?}");
        }
        if r[x] > 0.55 {
            assert!((r[sides] - 7.0).abs() < 1e-12, "{r:?}");
        }
        assert!((4.0 - 1e-12..=7.0 + 1e-12).contains(&r[sides]), "{r:?}");
    }
}

#[test]
fn one_t1_gives_the_hand_computed_plastic_rate() {
    // A rhombus A (-d, 0), B (d, 0), C (0, -e), D (0, e) about (0.5, 0.5), its four sides always
    // linked; A-B linked in the frames of iterations 0 and 1, C-D in those of 2, 3 and 4 (one T1).
    // Over the 4 frame pairs: the appeared minus disappeared links sum to diag(-4d^2, 4e^2); the
    // later frames hold 20 links (N = 5 a frame) of texture M = diag(20 d^2, 28 e^2) / 20; the
    // pushed area is 4 dA. T = diag(-4d^2, 4e^2) / (5 * 4 dA), and, M and T being diagonal,
    // P = -M^-1 T / 2 = diag(0.1, -1/14) / dA.
    let (d, e, da) = (0.1, 0.15, 5e-4);
    let at = [[0.5 - d, 0.5], [0.5 + d, 0.5], [0.5, 0.5 - e], [0.5, 0.5 + e]];
    let bubbles: Vec<(u64, [f64; 2])> = at.iter().enumerate().map(|(k, p)| (k as u64 + 1, *p)).collect();
    let frames = (0..=4u32)
        .map(|k| {
            let mut links = vec![(0, 2), (0, 3), (1, 2), (1, 3)];
            links.push(if k <= 1 { (0, 1) } else { (2, 3) });
            lattice_frame(k, &bubbles, &links)
        })
        .collect();
    let s = with_frames(4, 0, frames, Domain { length: 1.0, width: 1.0, periodic_y: false });
    assert_eq!(s.run.area_step, da);
    let (path, prefix) = write("plastic", &s);
    let (h, rows, _) = run_field(&path, &prefix, &["-q", "plastic", "--nx", "1", "--ny", "1"]);
    let r = &rows[0];
    let get = |n: &str| r[column(&h, n)];
    // Tolerance: round-off of a few sums of squares of 0.1 divided by 1e-2 (relative 1e-14).
    let tol = 1e-10;
    assert_eq!(get("links"), 20.0);
    assert!(
        (get("t_xx") + 4.0 * d * d / (20.0 * da)).abs() < tol && (get("t_yy") - 4.0 * e * e / (20.0 * da)).abs() < tol,
        "{r:?}"
    );
    assert!((get("p_xx") - 0.1 / da).abs() < tol, "{r:?}");
    assert!((get("p_yy") + 1.0 / 14.0 / da).abs() < tol, "{r:?}");
    assert!(get("p_xy").abs() < tol && get("t_xy").abs() < tol, "{r:?}");
    assert!((get("p_shear") - 0.5 * (0.1 + 1.0 / 14.0) / da).abs() < tol, "{r:?}");
}

fn decode_png(path: &Path) -> (usize, usize, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let px = buf.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    (info.width as usize, info.height as usize, px)
}

#[test]
fn the_picture_has_axes_a_colour_bar_a_title_and_the_obstacle_outline() {
    use foamreplay::figure::{NO_FOAM, layout};
    // The translation recording with a circular obstacle of radius 0.2 at (0.5, 0.5).
    let mut frames = Vec::new();
    for k in 0..=4u32 {
        let bubbles: Vec<(u64, [f64; 2])> = (0..100)
            .map(|b| (b as u64, [0.05 + 0.1 * (b % 10) as f64 + 0.01 * k as f64, 0.05 + 0.1 * (b / 10) as f64]))
            .collect();
        frames.push(lattice_frame(k, &bubbles, &[]));
    }
    let mut s = with_frames(4, 0, frames, Domain { length: 1.0, width: 1.0, periodic_y: false });
    let arc = outline_piece::Piece::Arc(outline_piece::Arc {
        centre: Some(Vec2 { x: 0.5, y: 0.5 }),
        radius: 0.2,
        start_angle: 0.0,
        sweep: std::f64::consts::TAU,
    });
    s.run.obstacle = Some(Obstacle {
        shape: "circle".into(),
        outline: vec![OutlinePiece { piece: Some(arc) }],
        area: std::f64::consts::PI * 0.04,
        centre: Some(Vec2 { x: 0.5, y: 0.5 }),
        ..Obstacle::default()
    });
    s.run.scene_name = "translation.toml".into();
    let (path, prefix) = write("picture", &s);
    let (_, _, stderr) = run_field(&path, &prefix, &["-q", "velocity", "--nx", "10", "--pixels", "40"]);
    let (w, h, px) = decode_png(&prefix.with_extension("png"));
    // The map's place (its left and top margins do not depend on the title).
    let l = layout(10, 10, 40, 0);
    assert_eq!(h, l.height, "{stderr}");
    assert!(w >= l.left + 400 + 100, "room for the colour bar: {w}");
    let at = |x: usize, y: usize| px[y * w + x];
    let map = |x: f64, y: f64| at(l.left + (x * 400.0) as usize, l.top + ((1.0 - y) * 400.0) as usize);
    // Inside the obstacle: the no-foam grey; on its outline (radius 0.2 from the centre): black.
    assert_eq!(map(0.5, 0.5), NO_FOAM);
    assert_eq!(map(0.62, 0.5), NO_FOAM);
    let ring = (0..8).filter(|&k| {
        let a = k as f64 * std::f64::consts::TAU / 8.0;
        map(0.5 + 0.2 * a.cos(), 0.5 + 0.2 * a.sin()) == [0, 0, 0]
    });
    assert!(ring.count() >= 6, "the outline is drawn at radius 0.2");
    // Outside it, between the arrows (horizontal, through the box centres), every box has the
    // same speed: the scale's top colour.
    assert_eq!(map(0.05, 0.92), [128, 0, 38]);
    // The title: dark pixels in the top rows; the x axis labels below the map; the colour bar
    // right of it with light and dark ends.
    let dark = |x0: usize, x1: usize, y0: usize, y1: usize| {
        (y0..y1).flat_map(|y| (x0..x1).map(move |x| (x, y))).filter(|&(x, y)| at(x, y) == [0, 0, 0]).count()
    };
    assert!(dark(0, w, 0, l.top - 4) > 200, "a title");
    assert!(dark(l.left, l.left + 400, l.top + 404, h) > 200, "x tick labels and the axis label");
    assert!(dark(0, l.left - 2, l.top, l.top + 400) > 100, "y tick labels");
    let bar_x = l.left + 400 + 27;
    // Its end rows are half a row inside the scale: nearly (not exactly) its end colours.
    assert!(at(bar_x, l.top + 1)[1] < 10, "the bar's top is the darkest colour: {:?}", at(bar_x, l.top + 1));
    assert!(at(bar_x, l.top + 398)[1] > 245, "its bottom the lightest: {:?}", at(bar_x, l.top + 398));
}

#[test]
fn bad_inputs_to_the_new_quantities_are_clear_errors() {
    let dir = scratch("field-bad");
    // One frame: no velocity.
    let s = with_frames(
        4,
        0,
        vec![lattice_frame(0, &[(1, [0.5, 0.5])], &[])],
        Domain { length: 1.0, width: 1.0, periodic_y: false },
    );
    let path = dir.join("one.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let out = foamreplay()
        .args(["field", path.to_str().unwrap(), "-q", "velocity", "-o", dir.join("o").to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = text(&out).1;
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("one.mcap") && stderr.contains("a velocity needs two"), "{stderr}");
    // A film naming a bubble that does not exist: the frame's iteration in the warning, and the
    // frames before it used.
    let mut frames: Vec<Frame> =
        (0..4).map(|k| lattice_frame(k, &[(1, [0.2, 0.5]), (2, [0.4, 0.5])], &[(0, 1)])).collect();
    frames[2].network.as_mut().unwrap().film_right[0] = 7;
    let s = with_frames(4, 0, frames, Domain { length: 1.0, width: 1.0, periodic_y: false });
    let path = dir.join("bad-film.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    let out = foamreplay()
        .args(["field", path.to_str().unwrap(), "-q", "texture", "-o", dir.join("t").to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = text(&out).1;
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning") && stderr.contains("iteration 2") && stderr.contains("between bubbles 0 and 7"),
        "{stderr}"
    );
    assert!(stderr.contains("(1 frames"), "{stderr}");
    // An unknown quantity: clap names the choices.
    let out = foamreplay().args(["field", path.to_str().unwrap(), "-q", "strain"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).1.contains("pressure, velocity, texture, t1, sides, plastic"), "{}", text(&out).1);
}
