//! The checks of one recorded frame, and of the `/run`, `/solver` and `/forces` messages.
use super::geometry::{self as g, Outline, P};
use super::{CheckError, Checks};
use foamproto::v1 as proto;
use std::path::Path;

/// Intervals into which a film is cut to test it against the obstacle (twice the solver's).
const FILM_SAMPLES: usize = 64;

/// What every frame of a recording is checked against: the channel, the tension, the obstacle.
pub(crate) struct Context {
    lx: f64,
    /// Wall distance, or the y period.
    height: f64,
    periodic_y: bool,
    gamma: f64,
    outline: Option<Outline>,
    centre: P,
    /// A radius about `centre` that the outline lies within.
    outline_reach: f64,
    /// Whether the file records `/forces` (runs with an obstacle).
    forces_topic: bool,
    /// A `run` (pushed: its frames have a seam), not a `relax`.
    pushed: bool,
}

impl Context {
    pub fn new(info: &proto::RunInfo, path: &Path) -> Result<Context, CheckError> {
        let d = info.domain.as_ref().ok_or_else(|| CheckError::NoDomain { path: path.to_path_buf() })?;
        let outline = match &info.obstacle {
            Some(o) => {
                Some(Outline::new(o).map_err(|source| CheckError::Outline { path: path.to_path_buf(), source })?)
            }
            None => None,
        };
        let centre = info.obstacle.as_ref().and_then(|o| o.centre).map_or([0.0; 2], |c| [c.x, c.y]);
        let outline_reach = outline.as_ref().map_or(0.0, |o| o.reach(centre));
        let forces_topic = info.recording.as_ref().is_some_and(|r| r.topics.iter().any(|t| t == "/forces"));
        Ok(Context {
            lx: d.length,
            height: d.width,
            periodic_y: d.periodic_y,
            gamma: info.gamma,
            outline,
            centre,
            outline_reach,
            forces_topic,
            pushed: info.command == "run",
        })
    }

    /// The image offset of a periodic shift (no y period between walls).
    fn offset(&self, sx: i32, sy: i32) -> P {
        let ly = if self.periodic_y { self.height } else { 0.0 };
        [sx as f64 * self.lx, sy as f64 * ly]
    }
}

fn finite(checks: &mut Checks, iteration: u64, name: &str, values: &[f64]) {
    for (i, &v) in values.iter().enumerate() {
        if !v.is_finite() {
            checks.finite.violation(iteration, format!("{name}[{i}]"), format!("{v}"));
        } else {
            checks.finite.checked += 1;
        }
    }
}

fn finite_one(checks: &mut Checks, iteration: u64, name: &str, v: f64) {
    finite(checks, iteration, name, &[v]);
}

/// The run's numbers are finite, and the outline closes and has the recorded perimeter and area.
pub(crate) fn check_run_info(ctx: &Context, info: &proto::RunInfo, checks: &mut Checks) {
    let d = info.domain.unwrap_or_default();
    finite(checks, 0, "RunInfo", &[d.length, d.width, info.gamma, info.area_step, info.t1_length]);
    if !(d.length > 0.0 && d.width > 0.0 && info.gamma > 0.0) {
        checks.topology.violation(
            0,
            "RunInfo".into(),
            format!("channel {} x {} and gamma {} must be positive", d.length, d.width, info.gamma),
        );
    }
    if let (Some(o), Some(outline)) = (&info.obstacle, &ctx.outline) {
        let c = o.centre.unwrap_or_default();
        finite(checks, 0, "RunInfo.obstacle", &[o.area, o.perimeter, c.x, c.y]);
        let l = ctx.lx;
        checks.boundary.value(0, || "outline closure".into(), outline.closure_gap() / l);
        checks.boundary.value(0, || "outline perimeter".into(), (outline.perimeter() - o.perimeter).abs() / l);
        checks.boundary.value(0, || "outline area".into(), (outline.area() - o.area).abs() / (l * l));
    }
}

/// A `/solver` message's numbers are finite.
pub(crate) fn check_solver(iteration: u64, s: &proto::SolverStats, checks: &mut Checks) {
    let values = [s.force_residual, s.area_residual, s.energy, s.wall_seconds, s.push_pressure_jump];
    finite(checks, iteration, "/solver", &values);
}

/// A `/events` message: finite positions, and as many events of each kind as its iteration's
/// `/solver` message counts.
pub(crate) fn check_events(
    iteration: u64,
    e: &proto::TopologyEvents,
    solver: Option<&proto::SolverStats>,
    checks: &mut Checks,
) {
    let positions: Vec<f64> = e.events.iter().flat_map(|e| vec2(e.position)).collect();
    finite(checks, iteration, "/events positions", &positions);
    let Some(s) = solver else { return };
    let count = |k: proto::EventKind| e.events.iter().filter(|x| x.kind == k as i32).count() as u64;
    let kinds = [
        ("t1", proto::EventKind::T1, s.t1),
        ("foot_on", proto::EventKind::FootOn, s.foot_on),
        ("foot_off", proto::EventKind::FootOff, s.foot_off),
        ("pinch_off", proto::EventKind::PinchOff, s.pinch_off),
    ];
    for (name, kind, counted) in kinds {
        if count(kind) != counted as u64 {
            checks.topology.violation(
                iteration,
                "/events".into(),
                format!("{} {name} events, /solver counts {counted}", count(kind)),
            );
        }
    }
}

fn vec2(v: Option<proto::Vec2>) -> P {
    v.map_or([f64::NAN; 2], |v| [v.x, v.y])
}

/// A `/forces` message on its own: finite, its sums are its parts', its jump is the `/solver`
/// one of the iteration (`j_solver`), and the momentum balance `width * J = drag` holds in a
/// walled channel (its residual recorded there and only there).
pub(crate) fn check_forces_message(
    ctx: &Context,
    iteration: u64,
    f: &proto::Forces,
    j_solver: Option<f64>,
    checks: &mut Checks,
) {
    let (n, pe, pp) = (vec2(f.network), vec2(f.pressure_exact), vec2(f.pressure_paper));
    let mut values = vec![n[0], n[1], pe[0], pe[1], pp[0], pp[1], f.drag, f.lift, f.drag_paper, f.lift_paper];
    values.extend([f.torque_network, f.torque_pressure, f.torque, f.push_pressure_jump]);
    values.extend(f.momentum_residual);
    finite(checks, iteration, "/forces", &values);
    let gamma = ctx.gamma;
    let mut sum = |name: &'static str, total: f64, a: f64, b: f64| {
        let v = (total - (a + b)).abs() / (gamma + a.abs() + b.abs());
        checks.forces.value(iteration, || format!("/forces {name} against its parts"), v);
    };
    sum("drag", f.drag, n[0], pe[0]);
    sum("lift", f.lift, n[1], pe[1]);
    sum("drag_paper", f.drag_paper, n[0], pp[0]);
    sum("lift_paper", f.lift_paper, n[1], pp[1]);
    sum("torque", f.torque, f.torque_network, f.torque_pressure);
    if f.iteration as u64 != iteration {
        checks.topology.violation(iteration, "/forces".into(), format!("records iteration {}", f.iteration));
    }
    if let Some(j) = j_solver {
        let v = (f.push_pressure_jump - j).abs() / gamma;
        checks.forces.value(iteration, || "push_pressure_jump against /solver".into(), v);
    }
    if ctx.periodic_y {
        if f.momentum_residual.is_some() {
            checks.forces.violation(
                iteration,
                "momentum_residual".into(),
                "recorded in a y-periodic channel, where it is not defined".into(),
            );
        }
        return;
    }
    let balance = ctx.height * f.push_pressure_jump - f.drag;
    checks.momentum.value(iteration, || "width * J - drag".into(), balance.abs() / gamma);
    match f.momentum_residual {
        Some(r) => checks.forces.value(
            iteration,
            || "momentum_residual against width * J - drag".into(),
            (r - balance).abs() / gamma,
        ),
        None => checks.forces.violation(iteration, "momentum_residual".into(), "absent in a walled channel".into()),
    }
}

/// The structure of a frame: array lengths, indices, side counts. `false` if the geometry
/// cannot be computed (then only these violations are reported for the frame).
fn structure_usable(
    iteration: u64,
    net: &proto::Network,
    b: &proto::Bubbles,
    seam: &[i32],
    checks: &mut Checks,
) -> bool {
    let mut problems = Vec::new();
    let mut bad = |what: String| problems.push(what);
    let mut report = |problems: Vec<String>| {
        let ok = problems.is_empty();
        for what in problems {
            checks.topology.violation(iteration, "network".into(), what);
        }
        ok
    };
    let nv = net.vertex_x.len();
    let nf = net.film_start.len();
    let nb = net.bubble_id.len();
    let nc = net.contact_boundary.len();
    let mut lengths = |group: &str, n: usize, arrays: &[(&str, usize)]| {
        for (name, len) in arrays {
            if *len != n {
                bad(format!("{name} has {len} entries for {n} {group}"));
            }
        }
    };
    lengths(
        "vertices",
        nv,
        &[
            ("vertex_y", net.vertex_y.len()),
            ("vertex_kind", net.vertex_kind.len()),
            ("vertex_boundary_coordinate", net.vertex_boundary_coordinate.len()),
        ],
    );
    lengths(
        "films",
        nf,
        &[
            ("film_end", net.film_end.len()),
            ("film_shift_x", net.film_shift_x.len()),
            ("film_shift_y", net.film_shift_y.len()),
            ("film_phi", net.film_phi.len()),
            ("film_left", net.film_left.len()),
            ("film_right", net.film_right.len()),
        ],
    );
    lengths(
        "bubbles",
        nb,
        &[
            ("bubble_target_area", net.bubble_target_area.len()),
            ("bubble_side_count", net.bubble_side_count.len()),
            ("Bubbles.area", b.area.len()),
            ("Bubbles.pressure", b.pressure.len()),
            ("Bubbles.centroid_x", b.centroid_x.len()),
            ("Bubbles.centroid_y", b.centroid_y.len()),
            ("Bubbles.sides", b.sides.len()),
        ],
    );
    lengths(
        "contacts",
        nc,
        &[
            ("contact_from", net.contact_from.len()),
            ("contact_to", net.contact_to.len()),
            ("contact_shift_x", net.contact_shift_x.len()),
            ("contact_shift_y", net.contact_shift_y.len()),
        ],
    );
    if !seam.is_empty() && seam.len() != nf {
        bad(format!("seam_periods has {} entries for {nf} films", seam.len()));
    }
    let total: u64 = net.bubble_side_count.iter().map(|&c| c as u64).sum();
    if total != net.bubble_sides.len() as u64 {
        bad(format!("the side counts add up to {total}, but there are {} sides", net.bubble_sides.len()));
    }
    if !problems.is_empty() {
        return report(problems);
    }
    let mut bad = |what: String| problems.push(what);
    let zeros = net.bubble_sides.iter().filter(|&&s| s == 0).count();
    if zeros != nc {
        bad(format!("{zeros} contact sides (0) for {nc} recorded contacts"));
    }
    for (name, list, n) in [
        ("film_start", &net.film_start, nv),
        ("film_end", &net.film_end, nv),
        ("contact_from", &net.contact_from, nv),
        ("contact_to", &net.contact_to, nv),
        ("film_left", &net.film_left, nb),
        ("film_right", &net.film_right, nb),
    ] {
        if let Some((i, v)) = list.iter().enumerate().find(|(_, v)| **v as usize >= n) {
            bad(format!("{name}[{i}] = {v} is out of range ({n})"));
        }
    }
    if let Some((i, s)) = net.bubble_sides.iter().enumerate().find(|(_, s)| s.unsigned_abs() as usize > nf) {
        bad(format!("bubble_sides[{i}] = {s} names no film ({nf})"));
    }
    if let Some((v, k)) = net.vertex_kind.iter().enumerate().find(|(_, k)| !(1..=4).contains(*k)) {
        bad(format!("vertex {v} has the unknown kind {k}"));
    }
    if let Some((c, k)) = net.contact_boundary.iter().enumerate().find(|(_, k)| !(1..=3).contains(*k)) {
        bad(format!("contact {c} has the unknown boundary {k}"));
    }
    report(problems)
}

/// A directed side of a bubble cycle.
#[derive(Clone, Copy)]
struct Directed {
    from: usize,
    to: usize,
    shift: [i32; 2],
    kind: SideKind,
}

#[derive(Clone, Copy, PartialEq)]
enum SideKind {
    Film { film: usize, forward: bool },
    Contact { contact: usize, boundary: i32 },
}

/// Check one frame: structure, boundary, angles, Laplace, areas, energy, forces.
pub(crate) fn check_frame(
    ctx: &Context,
    iteration: u64,
    frame: &proto::Frame,
    solver: Option<&proto::SolverStats>,
    forces: Option<&proto::Forces>,
    checks: &mut Checks,
    notes: &mut Vec<String>,
) {
    let Some(net) = frame.network.as_ref() else { return };
    let bubbles = frame.bubbles.clone().unwrap_or_default();
    let seam = &frame.seam_periods;
    for (name, values) in [
        ("vertex_x", &net.vertex_x),
        ("vertex_y", &net.vertex_y),
        ("vertex_boundary_coordinate", &net.vertex_boundary_coordinate),
        ("film_phi", &net.film_phi),
        ("bubble_target_area", &net.bubble_target_area),
        ("Bubbles.area", &bubbles.area),
        ("Bubbles.pressure", &bubbles.pressure),
        ("Bubbles.centroid_x", &bubbles.centroid_x),
        ("Bubbles.centroid_y", &bubbles.centroid_y),
    ] {
        finite(checks, iteration, name, values);
    }
    finite_one(checks, iteration, "Frame.energy", frame.energy);
    if frame.iteration as u64 != iteration {
        checks.topology.violation(iteration, "Frame".into(), format!("records iteration {}", frame.iteration));
    }
    if !structure_usable(iteration, net, &bubbles, seam, checks) {
        return;
    }
    let (nv, nf, nb) = (net.vertex_x.len(), net.film_start.len(), net.bubble_id.len());
    let gamma = ctx.gamma;
    let pos: Vec<P> = (0..nv).map(|v| [net.vertex_x[v], net.vertex_y[v]]).collect();
    let kind = |v: usize| proto::VertexKind::try_from(net.vertex_kind[v]).unwrap_or(proto::VertexKind::Unspecified);

    // Vertices: in the cell, on their boundary.
    let l = ctx.lx;
    for (v, &[x, y]) in pos.iter().enumerate() {
        let in_y = if ctx.periodic_y { (0.0..ctx.height).contains(&y) } else { (0.0..=ctx.height).contains(&y) };
        if !((0.0..l).contains(&x) && in_y) {
            checks.topology.violation(iteration, format!("vertex {v}"), format!("at ({x}, {y}), outside the cell"));
        }
        let coordinate = net.vertex_boundary_coordinate[v];
        match kind(v) {
            proto::VertexKind::WallBottom | proto::VertexKind::WallTop => {
                if ctx.periodic_y {
                    checks.topology.violation(iteration, format!("vertex {v}"), "a wall vertex on a torus".into());
                    continue;
                }
                let wall = if kind(v) == proto::VertexKind::WallBottom { 0.0 } else { ctx.height };
                checks.boundary.value(iteration, || format!("vertex {v} (wall)"), (y - wall).abs() / l);
                checks.boundary.value(
                    iteration,
                    || format!("vertex {v} (wall coordinate)"),
                    (coordinate - x).abs() / l,
                );
            }
            proto::VertexKind::Obstacle => match &ctx.outline {
                None => checks.topology.violation(
                    iteration,
                    format!("vertex {v}"),
                    "an obstacle vertex without obstacle".into(),
                ),
                Some(o) => {
                    if !(coordinate >= 0.0 && coordinate < o.perimeter()) {
                        checks.topology.violation(
                            iteration,
                            format!("vertex {v}"),
                            format!("arc length {coordinate} outside [0, {})", o.perimeter()),
                        );
                    }
                    let d = g::norm(g::sub(o.point(coordinate), [x, y]));
                    checks.boundary.value(iteration, || format!("vertex {v} (obstacle)"), d / l);
                }
            },
            _ => {}
        }
    }

    // Films: chords, and the tangents at their ends, gathered per vertex.
    let chords: Vec<P> = (0..nf)
        .map(|k| {
            let (a, b) = (net.film_start[k] as usize, net.film_end[k] as usize);
            g::sub(g::add(pos[b], ctx.offset(net.film_shift_x[k], net.film_shift_y[k])), pos[a])
        })
        .collect();
    let mut degree = vec![0usize; nv];
    let mut tangents: Vec<[P; 3]> = vec![[[0.0; 2]; 3]; nv];
    let mut usable = vec![true; nf];
    for k in 0..nf {
        let (a, b) = (net.film_start[k] as usize, net.film_end[k] as usize);
        let phi = net.film_phi[k];
        if !(g::norm(chords[k]) > 0.0 && phi.abs() < std::f64::consts::PI) {
            checks.topology.violation(iteration, format!("film {k}"), format!("chord {:?}, phi {phi}", chords[k]));
            usable[k] = false;
        }
        if !ctx.periodic_y && net.film_shift_y[k] != 0 {
            checks.topology.violation(iteration, format!("film {k}"), "a y shift between walls".into());
        }
        let (ta, tb) = g::end_tangents(chords[k], phi);
        for (v, t) in [(a, ta), (b, tb)] {
            if degree[v] < 3 {
                tangents[v][degree[v]] = t;
            }
            degree[v] += 1;
        }
    }
    for v in 0..nv {
        let expected = if kind(v) == proto::VertexKind::Free { 3 } else { 1 };
        if degree[v] != expected {
            checks.topology.violation(
                iteration,
                format!("vertex {v}"),
                format!("{} films meet at a {:?} vertex (expected {expected})", degree[v], kind(v)),
            );
            continue;
        }
        let t = tangents[v];
        if t.iter().take(degree[v]).any(|t| !(t[0].is_finite() && t[1].is_finite())) {
            continue;
        }
        match kind(v) {
            proto::VertexKind::Free => {
                checks.angle_free.value(iteration, || format!("vertex {v}"), g::plateau_deviation(t));
            }
            proto::VertexKind::WallBottom | proto::VertexKind::WallTop if !ctx.periodic_y => {
                let inward = if kind(v) == proto::VertexKind::WallBottom { [0.0, 1.0] } else { [0.0, -1.0] };
                checks.angle_wall.value(iteration, || format!("vertex {v}"), g::angle_between(t[0], inward));
            }
            proto::VertexKind::Obstacle => {
                if let Some(o) = &ctx.outline {
                    let n = o.normal(net.vertex_boundary_coordinate[v]);
                    checks.angle_obstacle.value(iteration, || format!("vertex {v}"), g::angle_between(t[0], n));
                }
            }
            _ => {}
        }
    }

    // Bubble cycles: every film once forward in its left bubble and once backward in its right
    // one; each side ends where the next starts; no net shift; contacts on their boundary.
    let mut cycles: Vec<Vec<Directed>> = Vec::with_capacity(nb);
    let (mut next_side, mut next_contact) = (0usize, 0usize);
    let mut seen = vec![[0u32; 2]; nf];
    for b in 0..nb {
        let count = net.bubble_side_count[b] as usize;
        let mut cycle = Vec::with_capacity(count);
        for &code in &net.bubble_sides[next_side..next_side + count] {
            if code == 0 {
                let c = next_contact;
                next_contact += 1;
                cycle.push(Directed {
                    from: net.contact_from[c] as usize,
                    to: net.contact_to[c] as usize,
                    shift: [net.contact_shift_x[c], net.contact_shift_y[c]],
                    kind: SideKind::Contact { contact: c, boundary: net.contact_boundary[c] },
                });
            } else {
                let k = (code.unsigned_abs() - 1) as usize;
                let forward = code > 0;
                let owner = if forward { net.film_left[k] } else { net.film_right[k] } as usize;
                if owner != b {
                    let side = if forward { "left" } else { "right" };
                    checks.topology.violation(
                        iteration,
                        format!("bubble {b}"),
                        format!(
                            "runs film {k} {}, but its {side} bubble is {owner}",
                            if forward { "forward" } else { "backward" }
                        ),
                    );
                }
                seen[k][usize::from(!forward)] += 1;
                let (s, e) = (net.film_start[k] as usize, net.film_end[k] as usize);
                let shift = [net.film_shift_x[k], net.film_shift_y[k]];
                cycle.push(if forward {
                    Directed { from: s, to: e, shift, kind: SideKind::Film { film: k, forward } }
                } else {
                    Directed {
                        from: e,
                        to: s,
                        shift: [-shift[0], -shift[1]],
                        kind: SideKind::Film { film: k, forward },
                    }
                });
            }
        }
        next_side += count;
        if cycle.is_empty() {
            checks.topology.violation(iteration, format!("bubble {b}"), "no sides".into());
        }
        let mut net_shift = [0i32; 2];
        for (i, d) in cycle.iter().enumerate() {
            let next = cycle[(i + 1) % cycle.len()];
            if d.to != next.from {
                checks.topology.violation(
                    iteration,
                    format!("bubble {b}"),
                    format!(
                        "side {i} ends at vertex {}, side {} starts at vertex {}",
                        d.to,
                        (i + 1) % cycle.len(),
                        next.from
                    ),
                );
            }
            net_shift = [net_shift[0] + d.shift[0], net_shift[1] + d.shift[1]];
            if let SideKind::Contact { contact, boundary } = d.kind {
                let want = match boundary {
                    1 => proto::VertexKind::WallBottom,
                    2 => proto::VertexKind::WallTop,
                    _ => proto::VertexKind::Obstacle,
                };
                let obstacle_ok = want != proto::VertexKind::Obstacle || (d.shift == [0, 0] && d.from != d.to);
                if kind(d.from) != want || kind(d.to) != want || !obstacle_ok {
                    checks.topology.violation(
                        iteration,
                        format!("contact {contact} (bubble {b})"),
                        format!("joins vertices {} and {} along {want:?}", d.from, d.to),
                    );
                }
            }
        }
        if net_shift != [0, 0] {
            checks.topology.violation(iteration, format!("bubble {b}"), format!("its cycle shifts by {net_shift:?}"));
        }
        let films = cycle.iter().filter(|d| matches!(d.kind, SideKind::Film { .. })).count();
        if films != bubbles.sides[b] as usize {
            checks.topology.violation(
                iteration,
                format!("bubble {b}"),
                format!("{films} films in its cycle, {} recorded sides", bubbles.sides[b]),
            );
        }
        cycles.push(cycle);
    }
    for (k, s) in seen.iter().enumerate() {
        if *s != [1, 1] {
            checks.topology.violation(
                iteration,
                format!("film {k}"),
                format!("run {} times forward and {} times backward (expected once each)", s[0], s[1]),
            );
        }
    }

    // Laplace on every film: gamma kappa = p_left - p_right + K J.
    let jump = solver.map(|s| s.push_pressure_jump).or(forces.map(|f| f.push_pressure_jump));
    let jump = jump.or((iteration == 0).then_some(0.0));
    let p = &bubbles.pressure;
    // A pushed frame without seam periods (recorded before they were): the seam films are not
    // known, so each film takes the period (-1, 0 or 1) that fits it best, and a note says so.
    let unknown_seam = ctx.pushed && seam.is_empty() && nf > 0 && jump.is_some_and(|j| j != 0.0);
    if unknown_seam {
        notes.push(
            "pushed frames without seam_periods (an older recording): Laplace's law takes, per film, the seam period -1, 0 or 1 that fits best"
                .into(),
        );
    }
    let mut skipped_seam = 0;
    for k in (0..nf).filter(|&k| usable[k]) {
        let periods: &[i32] = match seam.get(k) {
            _ if unknown_seam => &[-1, 0, 1],
            Some(p) => std::slice::from_ref(p),
            None => &[0],
        };
        let (left, right) = (net.film_left[k] as usize, net.film_right[k] as usize);
        let tension = gamma * g::curvature(chords[k], net.film_phi[k]);
        let mut residual = f64::INFINITY;
        for &periods in periods {
            let kj = match (periods, jump) {
                (0, _) => 0.0,
                (periods, Some(j)) => periods as f64 * j,
                (_, None) => continue,
            };
            let r = (tension - (p[left] - p[right] + kj)).abs();
            // A NaN must stay one (min would drop it).
            residual = if r.is_nan() { r } else { residual.min(r) };
            if residual.is_nan() {
                break;
            }
        }
        if residual == f64::INFINITY {
            skipped_seam += 1;
            continue;
        }
        // In units of gamma / chord: the solver's stopping criterion bounds exactly this.
        checks.laplace.value(iteration, || format!("film {k}"), residual * g::norm(chords[k]) / gamma);
    }
    if skipped_seam > 0 {
        notes.push(format!(
            "iteration {iteration}: no /solver or /forces message gives the push pressure jump: Laplace's law not checked on {skipped_seam} seam films"
        ));
    }

    // Areas: the corners' polygon (relative to the first corner), the films' segments, minus the
    // outline's bulge into the bubble along obstacle contacts.
    let mut total = 0.0;
    for (b, cycle) in cycles.iter().enumerate() {
        let Some(first) = cycle.first() else { continue };
        let origin = pos[first.from];
        let mut offset = [0i32; 2];
        let mut prev = [0.0; 2];
        let mut area = 0.0;
        let mut usable_bubble = true;
        for d in cycle {
            let corner = g::sub(g::add(pos[d.from], ctx.offset(offset[0], offset[1])), origin);
            area += 0.5 * g::cross(prev, corner);
            prev = corner;
            offset = [offset[0] + d.shift[0], offset[1] + d.shift[1]];
            match d.kind {
                SideKind::Film { film, forward } => {
                    usable_bubble &= usable[film];
                    let seg = g::segment_area(chords[film], net.film_phi[film]);
                    area += if forward { seg } else { -seg };
                }
                SideKind::Contact { boundary: 3, .. } => {
                    if let Some(o) = &ctx.outline {
                        let (s_from, s_to) =
                            (net.vertex_boundary_coordinate[d.from], net.vertex_boundary_coordinate[d.to]);
                        area -= o.stretch_area(s_to, s_from);
                    }
                }
                SideKind::Contact { .. } => {}
            }
        }
        if !usable_bubble {
            continue;
        }
        total += area;
        let target = net.bubble_target_area[b];
        checks.area_target.value(iteration, || format!("bubble {b}"), (area - target).abs() / target);
        checks.area_recorded.value(iteration, || format!("bubble {b}"), (area - bubbles.area[b]).abs() / target);
    }
    let channel = ctx.lx * ctx.height;
    let available = channel - ctx.outline.as_ref().map_or(0.0, Outline::area);
    checks.area_total.value(iteration, || "all bubbles".into(), (total - available).abs() / channel);

    // Energy: gamma times the arc lengths.
    let energy = gamma * (0..nf).filter(|&k| usable[k]).map(|k| g::arc_length(chords[k], net.film_phi[k])).sum::<f64>();
    checks.energy.value(iteration, || "Frame.energy".into(), (energy - frame.energy).abs() / energy);
    if let Some(s) = solver {
        checks.energy.value(iteration, || "SolverStats.energy".into(), (energy - s.energy).abs() / energy);
    }

    // No film enters the obstacle: points along every film that comes within reach of it (each
    // periodic image), against the recorded outline.
    if let Some(o) = &ctx.outline {
        let (c, reach) = (ctx.centre, ctx.outline_reach);
        let ny = if ctx.periodic_y { 1 } else { 0 };
        for k in (0..nf).filter(|&k| usable[k]) {
            let (chord, phi) = (chords[k], net.film_phi[k]);
            // The arc lies within half its chord plus its sagitta (at most its radius) of the
            // chord's midpoint.
            let half = 0.5 * g::norm(chord);
            let bulge = if phi.abs() <= std::f64::consts::FRAC_PI_2 {
                half * (0.5 * phi).tan().abs()
            } else {
                half / phi.sin().abs()
            };
            for (i, j) in (-1..=1).flat_map(|i| (-ny..=ny).map(move |j| (i, j))) {
                let start = g::add(pos[net.film_start[k] as usize], ctx.offset(i, j));
                let mid = g::add(start, g::scale(chord, 0.5));
                if g::norm(g::sub(mid, c)) > reach + half + bulge {
                    continue;
                }
                // The film lies within `half + bulge` of its chord's midpoint: when the outline
                // is farther than that from a midpoint outside it, the film cannot enter.
                let (depth, distance) = o.depth_and_distance(mid);
                if depth == 0.0 && distance > half + bulge {
                    continue;
                }
                let depth = (1..FILM_SAMPLES)
                    .map(|n| o.depth(g::add(start, g::film_point(chord, phi, n as f64 / FILM_SAMPLES as f64))))
                    .fold(0.0, f64::max);
                checks.obstacle_clear.value(iteration, || format!("film {k}"), depth / ctx.lx);
            }
        }
    }

    // Forces on the obstacle, from the frame alone.
    let Some(o) = &ctx.outline else {
        if forces.is_some() {
            checks.forces.violation(iteration, "/forces".into(), "forces recorded without obstacle".into());
        }
        return;
    };
    let Some(f) = forces else {
        if iteration > 0 && ctx.forces_topic {
            checks.forces.violation(iteration, "/forces".into(), "no /forces message for this frame".into());
        }
        return;
    };
    let c = ctx.centre;
    let (mut network, mut torque_network, mut feet) = ([0.0; 2], 0.0, 0usize);
    for v in (0..nv).filter(|&v| kind(v) == proto::VertexKind::Obstacle) {
        let s = net.vertex_boundary_coordinate[v];
        let n = o.normal(s);
        network = g::add(network, g::scale(n, gamma));
        torque_network += gamma * g::cross(g::sub(o.point(s), c), n);
        feet += 1;
    }
    let (mut exact, mut paper, mut torque_pressure, mut scale) = ([0.0; 2], [0.0; 2], 0.0, gamma * feet as f64);
    for (b, cycle) in cycles.iter().enumerate() {
        for d in cycle {
            if let SideKind::Contact { boundary: 3, .. } = d.kind {
                // The bubble presses on the stretch from its `to` end counter-clockwise to its
                // `from` end; the normal integrates to that stretch's chord turned by -90 degrees.
                let pb = p[b];
                let (a, e) =
                    (o.point(net.vertex_boundary_coordinate[d.to]), o.point(net.vertex_boundary_coordinate[d.from]));
                let chord = g::sub(e, a);
                exact = g::sub(exact, g::scale([chord[1], -chord[0]], pb));
                let mid = g::scale(g::add(a, e), 0.5);
                let n_mid = o.normal(o.nearest(mid));
                paper = g::sub(paper, g::scale(n_mid, pb * g::norm(chord)));
                let (ra, re) = (g::sub(a, c), g::sub(e, c));
                torque_pressure += 0.5 * pb * (g::dot(re, re) - g::dot(ra, ra));
                scale += pb.abs() * g::norm(chord);
            }
        }
    }
    let scale = scale.max(gamma);
    let arm = o.perimeter() / std::f64::consts::TAU;
    let (rn, re, rp) = (vec2(f.network), vec2(f.pressure_exact), vec2(f.pressure_paper));
    let drag = network[0] + exact[0];
    let compare = [
        ("network.x", network[0], rn[0], scale),
        ("network.y", network[1], rn[1], scale),
        ("pressure_exact.x", exact[0], re[0], scale),
        ("pressure_exact.y", exact[1], re[1], scale),
        ("pressure_paper.x", paper[0], rp[0], scale),
        ("pressure_paper.y", paper[1], rp[1], scale),
        ("drag", drag, f.drag, scale),
        ("lift", network[1] + exact[1], f.lift, scale),
        ("drag_paper", network[0] + paper[0], f.drag_paper, scale),
        ("lift_paper", network[1] + paper[1], f.lift_paper, scale),
        ("torque_network", torque_network, f.torque_network, scale * arm),
        ("torque_pressure", torque_pressure, f.torque_pressure, scale * arm),
        ("torque", torque_network + torque_pressure, f.torque, scale * arm),
    ];
    for (name, ours, recorded, s) in compare {
        checks.forces.value(iteration, || name.into(), (ours - recorded).abs() / s);
    }
    if let (false, Some(r)) = (ctx.periodic_y, f.momentum_residual) {
        let ours = ctx.height * f.push_pressure_jump - drag;
        checks.forces.value(iteration, || "momentum_residual".into(), (ours - r).abs() / scale);
    }
}
