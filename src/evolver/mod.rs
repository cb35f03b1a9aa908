//! Export to Brakke's Surface Evolver and running it: the independent cross-check of foamflow.
//!
//! The network is written in Evolver's 2D string model (`STRING`, `SPACE_DIMENSION 2`):
//!
//! - **Periodicity** is Evolver's torus model. The x period is `lx`; the y period is `ly` on a
//!   torus, and for a walled channel a dummy y period `2 * width` that no edge ever crosses. Every
//!   edge carries its two wrap flags (`*`, `+`, `-`), so a film's far end is the periodic image
//!   exactly as in foamflow's `Film::shift`.
//! - **Walls** are `constraint 1` (`y = 0`) and `constraint 2` (`y = width`). Wall vertices are on
//!   their constraint, so they slide along the wall. A wall contact (`Side::Contact`) becomes a
//!   straight edge on the same constraint with `density 0`: it bounds the bubble's facet (so the
//!   area is exact, the wall being straight) but carries no tension.
//! - **Films** become `k = ExportOptions::segments` straight edges of tension `density gamma`,
//!   whose `k - 1` interior vertices lie exactly on foamflow's arc (equal angle steps).
//! - **Bubbles**: one facet per bubble (its side cycle, counter-clockwise, so Evolver's facet area
//!   is positive), one body per facet with `volume` = the bubble's target area. The bubbles tile
//!   the domain, so their areas sum to the domain area identically and fixing all of them makes
//!   Evolver's constraint matrix singular: the *last* body is left free (its target is written in
//!   a comment). Evolver's pressures are then relative to the last bubble (its pressure prints as
//!   0); compare pressures after subtracting the mean.
//! - **Gauge**: with [`ExportOptions::pin_translation`] one vertex is `fixed` (a wall vertex in a
//!   channel), removing the periodic translation null mode.
//!
//! The flow of `foamflow bench --evolver` (a circular obstacle, the push, T1s): [`flow`].
//!
//! Relaxing in Evolver: [`relax_script`] (conjugate gradient to round-off, refinement, reports
//! parsed by [`parse_reports`]); Evolver 2.70's `hessian` diverges on these torus string networks.
//!
//! Representation and expected agreement: straight segments, not Evolver's `circular_arc_*`
//! methods (those need the quadratic model and `circular_arc_area` has no torus-wrap
//! corrections). A straight film is represented exactly. An arc of half-angle `phi` and chord
//! `d` split into `k` chords has length `d k sin(phi/k) / sin(phi)` and misses a part of its
//! segment area; both errors are `O(phi^2 / k^2)` relative (length: `-phi^2 / (6 k^2)` relative
//! to leading order). [`polygonal_energy`] and [`polygonal_area`] give the exact values of the
//! exported polygonal network, which Evolver reproduces to round-off; against `net.energy()` and
//! `net.area(b)` the agreement is `O(1/k^2)`. After relaxation in Evolver, energy and pressures
//! converge like `C / k^2` under refinement (`r` doubles `k`); Richardson extrapolation over two
//! refinements removes the leading term.
use crate::geometry::Vec2;
use crate::geometry::arc;
use crate::geometry::domain::{self, Shift, Wall, YBoundary};
use crate::network::{Anchor, Boundary, Network, Side};
use std::fmt::Write as _;
use std::io::{self, Read};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

pub mod flow;

/// Options of the export.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExportOptions {
    /// Straight edges per film (at least 1); interior vertices lie on the exact arc.
    pub segments: usize,
    /// Fix one vertex (`fixed`) to remove the translation invariance that periodicity gives
    /// (a wall vertex in a channel, whose y is held anyway; vertex 0 on a torus). It changes no
    /// equilibrium value, only removes the null mode.
    pub pin_translation: bool,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions { segments: 4, pin_translation: true }
    }
}

/// The network as a Surface Evolver datafile, each film as [`ExportOptions::default`]`().segments`
/// (4) straight edges through points of its exact arc. See the module docs for the representation;
/// agreement with `net.energy()` / `net.area(b)`: exact for straight films, `O(phi^2 / k^2)`
/// relative for arcs of half-angle `phi` with `k` segments (exactly [`polygonal_energy`] /
/// [`polygonal_area`] to round-off).
pub fn datafile(net: &Network) -> String {
    datafile_with(net, &ExportOptions::default())
}

/// The network as a Surface Evolver datafile with `opts.segments` straight edges per film.
///
/// Evolver element numbers: body and facet `b + 1` is bubble `b`; vertex `v + 1` is vertex `v`
/// (interior film points follow). Panics if a film or contact wraps by more than one period
/// (Evolver's wrap flags are +-1); [`Network::wrap_into_cell`] networks never do. Panics on a
/// network with an obstacle (not exported: scenes export the foam before the obstacle is grown).
pub fn datafile_with(net: &Network, opts: &ExportOptions) -> String {
    assert!(net.obstacle.is_none(), "the Evolver export writes obstacles only for the flow benchmark");
    write_datafile(net, opts, None)
}

/// The datafile writer of [`datafile_with`] and [`flow::flow_datafile`]; `flow` adds the circular
/// obstacle, the push and the films that may swap (see [`flow`]).
fn write_datafile(net: &Network, opts: &ExportOptions, flow: Option<&flow::FlowParts>) -> String {
    let k = opts.segments.max(1);
    let mut net = net.clone();
    net.wrap_into_cell();
    let dom = net.domain;
    let (py, walls) = match dom.y {
        YBoundary::Walls { width } => (2.0 * width, Some(width)),
        YBoundary::Periodic { ly } => (ly, None),
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "// foamflow network: {} bubbles, {} films, {} segments per film",
        net.bubbles.len(),
        net.films.len(),
        k
    );
    let _ = writeln!(s, "// gamma = {:.17e}", net.gamma);
    s.push_str("STRING\nSPACE_DIMENSION 2\n\nTORUS\nPERIODS\n");
    let _ = writeln!(s, "{:.17e} 0\n0 {:.17e}", dom.lx, py);
    if walls.is_none() {
        s.push_str("// torus: y periodic\n");
    } else {
        s.push_str("// walled channel: the y period is a dummy that no edge crosses\n");
    }
    if let Some(width) = walls {
        let _ = writeln!(s, "\nconstraint 1 // bottom wall\nformula: y = 0\n");
        let _ = writeln!(s, "constraint 2 // top wall\nformula: y = {width:.17e}\n");
    }
    if let Some(f) = flow {
        f.write_top(&mut s);
    }
    let wall_constraint = |w: Wall| match w {
        Wall::Bottom => 1,
        Wall::Top => 2,
    };
    let wrap_flags = |sh: Shift| -> String {
        let f = |c: i32| match c {
            0 => "*",
            1 => "+",
            -1 => "-",
            _ => panic!("an edge wraps by {c} periods: Evolver's wrap flags allow +-1"),
        };
        format!("{} {}", f(sh[0]), f(if walls.is_some() { 0 } else { sh[1] }))
    };

    // Vertices: network vertices first, then the interior points of each film.
    let pinned = if !opts.pin_translation {
        None
    } else if walls.is_some() {
        net.vertices.iter().position(|v| matches!(v.anchor, Anchor::Wall(_)))
    } else {
        (!net.vertices.is_empty()).then_some(0)
    };
    s.push_str("\nVERTICES\n");
    for (i, v) in net.vertices.iter().enumerate() {
        let _ = write!(s, "{} {:.17e} {:.17e}", i + 1, v.pos.x, v.pos.y);
        match v.anchor {
            Anchor::Wall(w) => {
                let _ = write!(s, " constraint {}", wall_constraint(w));
            }
            Anchor::Obstacle { .. } => {
                let _ = write!(s, " constraint {}", flow::OBSTACLE_CONSTRAINT);
            }
            Anchor::Free => {}
        }
        if Some(i) == pinned {
            s.push_str(" fixed // pins the periodic translation");
        }
        s.push('\n');
    }
    let mut next_vertex = net.vertices.len() + 1;
    // Per film: its chain of (Evolver vertex id, shift of that point relative to ends[0]'s cell).
    let mut chains: Vec<Vec<(usize, Shift)>> = Vec::with_capacity(net.films.len());
    for (fi, f) in net.films.iter().enumerate() {
        let a = net.vertices[f.ends[0]].pos;
        let chord = net.chord(fi);
        let mut chain = vec![(f.ends[0] + 1, [0, 0])];
        for j in 1..k {
            let p = a + arc::point_at(chord, f.phi, j as f64 / k as f64);
            let sh = dom.wrap_shift(p);
            let q = p - dom.offset(sh);
            let _ = writeln!(s, "{} {:.17e} {:.17e} // film {} point {}", next_vertex, q.x, q.y, fi, j);
            chain.push((next_vertex, sh));
            next_vertex += 1;
        }
        chain.push((f.ends[1] + 1, f.shift));
        chains.push(chain);
    }

    // Edges: k per film (film fi's j-th segment is edge fi * k + j + 1), then one per contact.
    s.push_str("\nEDGES\n");
    for (fi, chain) in chains.iter().enumerate() {
        for j in 0..k {
            let (va, sa) = chain[j];
            let (vb, sb) = chain[j + 1];
            let extra = flow.map(|f| f.edge_attributes(fi)).unwrap_or_default();
            let _ = writeln!(
                s,
                "{} {} {} {} density {:.17e}{} // film {}",
                fi * k + j + 1,
                va,
                vb,
                wrap_flags(domain::add(sb, domain::neg(sa))),
                net.gamma,
                extra,
                fi
            );
        }
    }
    let mut next_edge = net.films.len() * k + 1;
    let mut facets: Vec<Vec<i64>> = Vec::with_capacity(net.bubbles.len());
    for (bi, b) in net.bubbles.iter().enumerate() {
        let mut loop_ = Vec::new();
        for &side in &b.sides {
            match side {
                Side::Film { film, reversed: false } => {
                    loop_.extend((0..k).map(|j| (film * k + j + 1) as i64));
                }
                Side::Film { film, reversed: true } => {
                    loop_.extend((0..k).rev().map(|j| -((film * k + j + 1) as i64)));
                }
                Side::Contact { boundary: Boundary::Wall(wall), from, to, shift } => {
                    let _ = writeln!(
                        s,
                        "{} {} {} {} density 0 constraint {} // wall contact of bubble {}",
                        next_edge,
                        from + 1,
                        to + 1,
                        wrap_flags(shift),
                        wall_constraint(wall),
                        bi
                    );
                    loop_.push(next_edge as i64);
                    next_edge += 1;
                }
                Side::Contact { boundary: Boundary::Obstacle, from, to, .. } => {
                    let _ = writeln!(
                        s,
                        "{} {} {} * * density 0 constraint {} // obstacle contact of bubble {}",
                        next_edge,
                        from + 1,
                        to + 1,
                        flow::OBSTACLE_CONSTRAINT,
                        bi
                    );
                    loop_.push(next_edge as i64);
                    next_edge += 1;
                }
            }
        }
        facets.push(loop_);
    }

    s.push_str("\nFACES\n");
    for (bi, l) in facets.iter().enumerate() {
        let _ = write!(s, "{}", bi + 1);
        for e in l {
            let _ = write!(s, " {e}");
        }
        s.push('\n');
    }
    s.push_str("\nBODIES\n");
    let n = net.bubbles.len();
    for (bi, b) in net.bubbles.iter().enumerate() {
        if flow.is_some() {
            // The obstacle's chords make the sum of the areas vary: every body is fixed.
            let _ = writeln!(
                s,
                "{} {} volume {:.17e} // bubble id {}, target area {:.17e}",
                bi + 1,
                bi + 1,
                flow::evolver_volume(&net, bi),
                b.id,
                b.target_area
            );
        } else if bi + 1 < n {
            let _ = writeln!(s, "{} {} volume {:.17e} // bubble id {}", bi + 1, bi + 1, b.target_area, b.id);
        } else {
            let _ = writeln!(
                s,
                "{} {} // bubble id {}, target area {:.17e}: left free (areas sum to the domain area)",
                bi + 1,
                bi + 1,
                b.id,
                b.target_area
            );
        }
    }
    s.push_str("\n// Bubbles' target areas, in body order:\n");
    for (bi, b) in net.bubbles.iter().enumerate() {
        let _ = writeln!(s, "// target {} {:.17e}", bi + 1, b.target_area);
    }
    s
}

/// Length of a film represented by `k` chords inscribed in its arc.
pub fn polygonal_length(chord: Vec2, phi: f64, k: usize) -> f64 {
    let k = k.max(1) as f64;
    let g = arc::ShapeFunctions::at(phi).g; // phi / sin(phi)
    let gk = arc::ShapeFunctions::at(phi / k).g;
    // k chords of length d sin(phi/k) / sin(phi) = d g(phi) / (k g(phi/k)).
    chord.norm() * g / gk
}

/// Signed area between the chord and the `k`-chord polygon inscribed in the arc.
pub fn polygonal_segment_area(chord: Vec2, phi: f64, k: usize) -> f64 {
    // The full segment minus the k small segments cut off by the chords.
    let kf = k.max(1) as f64;
    let d_small = polygonal_length(chord, phi, k) / kf;
    arc::segment_area(chord, phi) - kf * d_small * d_small * arc::ShapeFunctions::at(phi / kf).h
}

/// Energy of the exported polygonal network (`k` segments per film), as Evolver computes it.
pub fn polygonal_energy(net: &Network, k: usize) -> f64 {
    net.gamma * (0..net.films.len()).map(|f| polygonal_length(net.chord(f), net.films[f].phi, k)).sum::<f64>()
}

/// Area of bubble `b` in the exported polygonal network (`k` segments per film).
pub fn polygonal_area(net: &Network, b: usize, k: usize) -> f64 {
    let mut a = net.area(b);
    for &s in &net.bubbles[b].sides {
        if let Side::Film { film, reversed } = s {
            let (c, phi) = (net.chord(film), net.films[film].phi);
            let lost = arc::segment_area(c, phi) - polygonal_segment_area(c, phi, k);
            a -= if reversed { -lost } else { lost };
        }
    }
    a
}

/// The Evolver command: `$EVOLVER` if set, else `evolver` on the `PATH`; `None` if neither exists.
pub fn evolver_binary() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("EVOLVER") {
        let p = PathBuf::from(p);
        return p.is_file().then_some(p);
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join("evolver")).find(|p| p.is_file())
}

/// Default time limit of [`run_evolver`].
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(300);

/// Run Evolver non-interactively on `datafile` with the commands `script` (Evolver command
/// language; `q` is appended) and return its standard output. Same as
/// [`run_evolver_with_timeout`] with [`DEFAULT_TIMEOUT`].
pub fn run_evolver(datafile: &str, script: &str) -> io::Result<String> {
    run_evolver_with_timeout(datafile, script, DEFAULT_TIMEOUT)
}

/// Run Evolver (`evolver -x -f script datafile`, stdin closed, so it exits after the script or on
/// the first error) in a fresh temporary directory. The process is killed after `timeout`
/// (error kind `TimedOut`); a non-zero exit status is an error carrying the output.
pub fn run_evolver_with_timeout(datafile: &str, script: &str, timeout: Duration) -> io::Result<String> {
    let bin = evolver_binary().ok_or_else(|| {
        io::Error::new(io::ErrorKind::NotFound, "Surface Evolver not found (set EVOLVER or install evolver-nox)")
    })?;
    static COUNTER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    let dir = std::env::temp_dir().join(format!(
        "foamflow-evolver-{}-{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        nanos
    ));
    std::fs::create_dir_all(&dir)?;
    let result = (|| {
        let fe = dir.join("network.fe");
        let cmd = dir.join("script.cmd");
        std::fs::write(&fe, datafile)?;
        std::fs::write(&cmd, format!("{script}\nq\n"))?;
        let mut child = Command::new(&bin)
            .arg("-x")
            .arg("-f")
            .arg(&cmd)
            .arg(&fe)
            .current_dir(&dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?;
        let mut out_pipe = child.stdout.take().expect("piped stdout");
        let mut err_pipe = child.stderr.take().expect("piped stderr");
        let out_thread = std::thread::spawn(move || {
            let mut b = Vec::new();
            let _ = out_pipe.read_to_end(&mut b);
            b
        });
        let err_thread = std::thread::spawn(move || {
            let mut b = Vec::new();
            let _ = err_pipe.read_to_end(&mut b);
            b
        });
        let start = Instant::now();
        let status = loop {
            if let Some(st) = child.try_wait()? {
                break Some(st);
            }
            if start.elapsed() > timeout {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            std::thread::sleep(Duration::from_millis(5));
        };
        let out = String::from_utf8_lossy(&out_thread.join().unwrap_or_default()).into_owned();
        let err = String::from_utf8_lossy(&err_thread.join().unwrap_or_default()).into_owned();
        match status {
            None => Err(io::Error::new(
                io::ErrorKind::TimedOut,
                format!("evolver killed after {timeout:?}; output tail:\n{}", tail(&out, 2000)),
            )),
            Some(st) if !st.success() => Err(io::Error::other(format!(
                "evolver exited with {st}; stderr:\n{err}\noutput tail:\n{}",
                tail(&out, 4000)
            ))),
            Some(_) => Ok(out),
        }
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn tail(s: &str, n: usize) -> &str {
    let mut i = s.len().saturating_sub(n);
    while !s.is_char_boundary(i) {
        i += 1;
    }
    &s[i..]
}

/// Evolver commands that print a machine-readable report (parsed by [`parse_reports`]): the total
/// energy, then each body's id, area and pressure.
pub const REPORT_COMMANDS: &str = r#"printf "@@ENERGY %.17g\n", total_energy
foreach body bb do printf "@@BODY %d %.17g %.17g\n", bb.id, bb.volume, bb.pressure
printf "@@END\n""#;

/// One report printed by [`REPORT_COMMANDS`]; index = body id - 1 = bubble index.
#[derive(Clone, Debug, PartialEq)]
pub struct EvolverReport {
    pub energy: f64,
    pub areas: Vec<f64>,
    /// Evolver's body pressures (Lagrange multipliers of the area constraints; the free last body
    /// prints 0).
    pub pressures: Vec<f64>,
}

/// Every report printed by [`REPORT_COMMANDS`] in Evolver's output, in order. Echoed command
/// lines (which contain the format strings) are skipped.
pub fn parse_reports(stdout: &str) -> Vec<EvolverReport> {
    let mut out = Vec::new();
    let mut cur: Option<EvolverReport> = None;
    for line in stdout.lines() {
        let Some(i) = line.find("@@") else { continue };
        let rest = &line[i + 2..];
        if rest.contains('%') || rest.contains('"') {
            continue;
        }
        let mut tok = rest.split_whitespace();
        match tok.next() {
            Some("ENERGY") => {
                if let Some(e) = tok.next().and_then(|t| t.parse().ok()) {
                    cur = Some(EvolverReport { energy: e, areas: Vec::new(), pressures: Vec::new() });
                }
            }
            Some("BODY") => {
                let nums: Vec<f64> = tok.filter_map(|t| t.parse().ok()).collect();
                if let (Some(r), [id, a, p]) = (cur.as_mut(), nums.as_slice()) {
                    let id = *id as usize;
                    if id >= 1 {
                        if r.areas.len() < id {
                            r.areas.resize(id, f64::NAN);
                            r.pressures.resize(id, f64::NAN);
                        }
                        r.areas[id - 1] = *a;
                        r.pressures[id - 1] = *p;
                    }
                }
            }
            Some("END") => {
                if let Some(r) = cur.take() {
                    out.push(r);
                }
            }
            _ => {}
        }
    }
    out
}

/// A relaxation script for Evolver (the convergence loop was measured to reach round-off; Evolver's
/// `hessian` diverges on these torus string networks, so it is not used): conjugate gradient
/// (`U`), then `g 25` chunks until the energy changes by less than `1e-13` relative over a chunk
/// (at most 400 chunks), a report ([`REPORT_COMMANDS`]), and `refinements` times: `r` (doubling
/// the segments per film), relax again, report. Also prints `@@ITER n` (chunks used) per level.
pub fn relax_script(refinements: usize) -> String {
    let mut s = String::new();
    s.push_str("U\n");
    s.push_str("ffrelax := { olde := 1e30; itn := 0; while (abs(olde - total_energy) > 1e-13*total_energy and itn < 400) do { olde := total_energy; g 25; itn += 1 }; printf \"@@ITER %d\\n\", itn }\n");
    s.push_str("ffrelax\n");
    s.push_str(REPORT_COMMANDS);
    s.push('\n');
    for _ in 0..refinements {
        s.push_str("r\nffrelax\n");
        s.push_str(REPORT_COMMANDS);
        s.push('\n');
    }
    s
}

/// Richardson extrapolation of a quantity converging like `C / k^2`, from its values at `k` and
/// `2k`: `(4 f(2k) - f(k)) / 3`.
pub fn richardson(f_k: f64, f_2k: f64) -> f64 {
    (4.0 * f_2k - f_k) / 3.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygonal_length_and_area_limits() {
        let c = Vec2::new(0.3, -0.1);
        for &phi in &[-1.2, 0.0, 0.4, 2.0] {
            assert!((polygonal_length(c, phi, 1) - c.norm()).abs() < 1e-15);
            assert!(polygonal_segment_area(c, phi, 1).abs() < 1e-15);
            let l = polygonal_length(c, phi, 1000);
            assert!((l - arc::length(c, phi)).abs() < 1e-6);
            // Sum of chords through arc::point_at.
            let k = 7;
            let s: f64 = (0..k)
                .map(|j| {
                    (arc::point_at(c, phi, (j + 1) as f64 / k as f64) - arc::point_at(c, phi, j as f64 / k as f64))
                        .norm()
                })
                .sum();
            assert!((s - polygonal_length(c, phi, k)).abs() < 1e-14);
            // Shoelace of the chord polygon closed by the chord (right side positive).
            let pts: Vec<Vec2> = (0..=k).map(|j| arc::point_at(c, phi, j as f64 / k as f64)).collect();
            let mut a = 0.0;
            for j in 0..k {
                a += arc::cross(pts[j], pts[j + 1]);
            }
            // Polygon 0 -> ... -> c -> 0 has signed area a/2 (ccw positive): a right bulge runs ccw.
            assert!(
                (0.5 * a - polygonal_segment_area(c, phi, k)).abs() < 1e-14,
                "{phi}: {} vs {}",
                0.5 * a,
                polygonal_segment_area(c, phi, k)
            );
        }
    }
}
