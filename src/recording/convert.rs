//! The simulation's state as recording messages, and back (a checkpoint's network for resume).
use crate::counters::{StageCounters, Timer};
use crate::flow::{Equilibrium, FlowState, IterationRecord};
use crate::geometry::Vec2;
use crate::geometry::domain::{Domain, Wall, YBoundary};
use crate::geometry::outline::{Outline, Piece};
use crate::network::{Anchor, Boundary, Bubble, Film, Network, Side, Vertex};
use crate::push::{Multipliers, PushConstraint};
use crate::topology::{ChangeEvent, ChangeKind};
use foamproto::v1 as proto;

/// Why a message cannot be turned back into a state.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ConvertError(pub String);

fn vec2(v: Vec2) -> Option<proto::Vec2> {
    Some(proto::Vec2 { x: v.x, y: v.y })
}

fn pair(v: [f64; 2]) -> Option<proto::Vec2> {
    Some(proto::Vec2 { x: v[0], y: v[1] })
}

fn boundary_kind(b: Boundary) -> proto::BoundaryKind {
    match b {
        Boundary::Wall(Wall::Bottom) => proto::BoundaryKind::WallBottom,
        Boundary::Wall(Wall::Top) => proto::BoundaryKind::WallTop,
        Boundary::Obstacle => proto::BoundaryKind::Obstacle,
    }
}

/// The film network, exactly (every coordinate and angle as the same f64).
pub fn network(net: &Network) -> proto::Network {
    let nv = net.vertices.len();
    let nf = net.films.len();
    let mut m = proto::Network {
        vertex_x: Vec::with_capacity(nv),
        vertex_y: Vec::with_capacity(nv),
        vertex_kind: Vec::with_capacity(nv),
        vertex_boundary_coordinate: Vec::with_capacity(nv),
        film_start: Vec::with_capacity(nf),
        film_end: Vec::with_capacity(nf),
        film_shift_x: Vec::with_capacity(nf),
        film_shift_y: Vec::with_capacity(nf),
        film_phi: Vec::with_capacity(nf),
        film_left: Vec::with_capacity(nf),
        film_right: Vec::with_capacity(nf),
        bubble_id: Vec::with_capacity(net.bubbles.len()),
        bubble_target_area: Vec::with_capacity(net.bubbles.len()),
        bubble_side_count: Vec::with_capacity(net.bubbles.len()),
        bubble_sides: Vec::with_capacity(2 * nf),
        ..Default::default()
    };
    for v in &net.vertices {
        m.vertex_x.push(v.pos.x);
        m.vertex_y.push(v.pos.y);
        let (kind, coordinate) = match v.anchor {
            Anchor::Free => (proto::VertexKind::Free, 0.0),
            Anchor::Wall(Wall::Bottom) => (proto::VertexKind::WallBottom, v.pos.x),
            Anchor::Wall(Wall::Top) => (proto::VertexKind::WallTop, v.pos.x),
            Anchor::Obstacle { s } => (proto::VertexKind::Obstacle, s),
        };
        m.vertex_kind.push(kind as i32);
        m.vertex_boundary_coordinate.push(coordinate);
    }
    for f in &net.films {
        m.film_start.push(f.ends[0] as u32);
        m.film_end.push(f.ends[1] as u32);
        m.film_shift_x.push(f.shift[0]);
        m.film_shift_y.push(f.shift[1]);
        m.film_phi.push(f.phi);
        m.film_left.push(f.bubbles[0] as u32);
        m.film_right.push(f.bubbles[1] as u32);
    }
    for b in &net.bubbles {
        m.bubble_id.push(b.id);
        m.bubble_target_area.push(b.target_area);
        m.bubble_side_count.push(b.sides.len() as u32);
        for side in &b.sides {
            match *side {
                Side::Film { film, reversed } => {
                    let k = film as i32 + 1;
                    m.bubble_sides.push(if reversed { -k } else { k });
                }
                Side::Contact { boundary, from, to, shift } => {
                    m.bubble_sides.push(0);
                    m.contact_boundary.push(boundary_kind(boundary) as i32);
                    m.contact_from.push(from as u32);
                    m.contact_to.push(to as u32);
                    m.contact_shift_x.push(shift[0]);
                    m.contact_shift_y.push(shift[1]);
                }
            }
        }
    }
    m
}

/// A recorded network in the channel `domain` with film tension `gamma` and the obstacle
/// `obstacle` (which the message does not hold: they are the scene's). Every index and length is
/// checked; the network's own invariants are left to [`Network::validate`].
pub fn network_from(
    m: &proto::Network,
    domain: Domain,
    gamma: f64,
    obstacle: Option<Outline>,
) -> Result<Network, ConvertError> {
    let fail = |s: String| Err(ConvertError(s));
    let nv = m.vertex_x.len();
    if m.vertex_y.len() != nv || m.vertex_kind.len() != nv || m.vertex_boundary_coordinate.len() != nv {
        return fail(format!("the vertex arrays have different lengths ({nv} x coordinates)"));
    }
    let nf = m.film_start.len();
    let film_lengths =
        [m.film_end.len(), m.film_shift_x.len(), m.film_shift_y.len(), m.film_phi.len(), m.film_left.len()];
    if film_lengths.iter().chain([&m.film_right.len()]).any(|&n| n != nf) {
        return fail(format!("the film arrays have different lengths ({nf} starts)"));
    }
    let nb = m.bubble_id.len();
    if m.bubble_target_area.len() != nb || m.bubble_side_count.len() != nb {
        return fail(format!("the bubble arrays have different lengths ({nb} ids)"));
    }
    let nc = m.contact_boundary.len();
    let contact_lengths = [m.contact_from.len(), m.contact_to.len(), m.contact_shift_x.len(), m.contact_shift_y.len()];
    if contact_lengths.iter().any(|&n| n != nc) {
        return fail(format!("the contact arrays have different lengths ({nc} boundaries)"));
    }
    let vertex = |i: u32, what: &str| -> Result<usize, ConvertError> {
        if (i as usize) < nv { Ok(i as usize) } else { Err(ConvertError(format!("{what} {i} is not a vertex"))) }
    };
    let bubble = |i: u32, what: &str| -> Result<usize, ConvertError> {
        if (i as usize) < nb { Ok(i as usize) } else { Err(ConvertError(format!("{what} {i} is not a bubble"))) }
    };
    let mut vertices = Vec::with_capacity(nv);
    for v in 0..nv {
        let pos = Vec2::new(m.vertex_x[v], m.vertex_y[v]);
        let anchor = match proto::VertexKind::try_from(m.vertex_kind[v]) {
            Ok(proto::VertexKind::Free) => Anchor::Free,
            Ok(proto::VertexKind::WallBottom) => Anchor::Wall(Wall::Bottom),
            Ok(proto::VertexKind::WallTop) => Anchor::Wall(Wall::Top),
            Ok(proto::VertexKind::Obstacle) => Anchor::Obstacle { s: m.vertex_boundary_coordinate[v] },
            _ => return fail(format!("vertex {v} has the unknown kind {}", m.vertex_kind[v])),
        };
        vertices.push(Vertex { pos, anchor });
    }
    let mut films = Vec::with_capacity(nf);
    for f in 0..nf {
        films.push(Film {
            ends: [vertex(m.film_start[f], "a film start")?, vertex(m.film_end[f], "a film end")?],
            shift: [m.film_shift_x[f], m.film_shift_y[f]],
            phi: m.film_phi[f],
            bubbles: [
                bubble(m.film_left[f], "a film's left bubble")?,
                bubble(m.film_right[f], "a film's right bubble")?,
            ],
        });
    }
    let total: u64 = m.bubble_side_count.iter().map(|&c| c as u64).sum();
    if total != m.bubble_sides.len() as u64 {
        return fail(format!("the side counts add up to {total}, but there are {} sides", m.bubble_sides.len()));
    }
    let (mut next_side, mut next_contact) = (0usize, 0usize);
    let mut bubbles = Vec::with_capacity(nb);
    for b in 0..nb {
        let count = m.bubble_side_count[b] as usize;
        let mut sides = Vec::with_capacity(count);
        for &code in &m.bubble_sides[next_side..next_side + count] {
            if code == 0 {
                let c = next_contact;
                if c >= nc {
                    return fail(format!("bubble {b} has more contacts than the {nc} recorded"));
                }
                next_contact += 1;
                let boundary = match proto::BoundaryKind::try_from(m.contact_boundary[c]) {
                    Ok(proto::BoundaryKind::WallBottom) => Boundary::Wall(Wall::Bottom),
                    Ok(proto::BoundaryKind::WallTop) => Boundary::Wall(Wall::Top),
                    Ok(proto::BoundaryKind::Obstacle) => Boundary::Obstacle,
                    _ => return fail(format!("contact {c} has the unknown boundary {}", m.contact_boundary[c])),
                };
                sides.push(Side::Contact {
                    boundary,
                    from: vertex(m.contact_from[c], "a contact start")?,
                    to: vertex(m.contact_to[c], "a contact end")?,
                    shift: [m.contact_shift_x[c], m.contact_shift_y[c]],
                });
            } else {
                let film = (code.unsigned_abs() - 1) as usize;
                if film >= nf {
                    return fail(format!("bubble {b} has the side {code}, but there are {nf} films"));
                }
                sides.push(Side::Film { film, reversed: code < 0 });
            }
        }
        next_side += count;
        bubbles.push(Bubble { id: m.bubble_id[b], target_area: m.bubble_target_area[b], sides });
    }
    if next_contact != nc {
        return fail(format!("{nc} contacts are recorded, but the bubbles use {next_contact}"));
    }
    Ok(Network { domain, gamma, vertices, films, bubbles, obstacle })
}

/// The foam at an iteration: the network and each bubble's area, pressure, centroid and sides.
pub fn frame(iteration: usize, net: &Network, pressures: &[f64]) -> proto::Frame {
    let nb = net.bubbles.len();
    let mut bubbles = proto::Bubbles {
        area: Vec::with_capacity(nb),
        pressure: pressures.to_vec(),
        centroid_x: Vec::with_capacity(nb),
        centroid_y: Vec::with_capacity(nb),
        sides: Vec::with_capacity(nb),
    };
    for b in 0..nb {
        bubbles.area.push(net.area(b));
        let c = crate::topology::in_cell(net, net.centroid(b));
        bubbles.centroid_x.push(c.x);
        bubbles.centroid_y.push(c.y);
        bubbles.sides.push(net.film_sides(b) as u32);
    }
    proto::Frame {
        iteration: iteration as u32,
        network: Some(network(net)),
        bubbles: Some(bubbles),
        energy: net.energy(),
        // A flow's seam is the push's, not the network's: the recording session adds it.
        seam_periods: Vec::new(),
    }
}

/// The forces of an iteration; `None` without obstacle.
pub fn forces(r: &IterationRecord) -> Option<proto::Forces> {
    let f = r.forces?;
    Some(proto::Forces {
        iteration: r.iteration as u32,
        network: pair(f.network),
        pressure_paper: pair(f.pressure_paper),
        pressure_exact: pair(f.pressure_exact),
        drag: f.drag,
        lift: f.lift,
        drag_paper: f.drag_paper,
        lift_paper: f.lift_paper,
        torque_network: f.torque_network,
        torque_pressure: f.torque_pressure,
        torque: f.torque,
        push_pressure_jump: r.push_pressure_jump,
        momentum_residual: r.momentum_residual,
    })
}

/// An iteration's record back from its `/solver` message and, with an obstacle, its `/forces`
/// message (the inverse of [`forces`] and [`solver_stats`]; the events are not kept).
pub fn record_from(s: &proto::SolverStats, f: Option<&proto::Forces>) -> IterationRecord {
    let v = |v: Option<proto::Vec2>| v.map_or([0.0; 2], |v| [v.x, v.y]);
    IterationRecord {
        iteration: s.iteration as usize,
        forces: f.map(|f| crate::forces::ObstacleForces {
            network: v(f.network),
            pressure_paper: v(f.pressure_paper),
            pressure_exact: v(f.pressure_exact),
            drag: f.drag,
            lift: f.lift,
            drag_paper: f.drag_paper,
            lift_paper: f.lift_paper,
            torque_network: f.torque_network,
            torque_pressure: f.torque_pressure,
            torque: f.torque,
        }),
        push_pressure_jump: s.push_pressure_jump,
        momentum_residual: f.and_then(|f| f.momentum_residual),
        topology: crate::topology::PassCounts {
            t1: s.t1 as usize,
            foot_on: s.foot_on as usize,
            foot_off: s.foot_off as usize,
            pinch_off: s.pinch_off as usize,
            events: Vec::new(),
        },
        newton_steps: s.newton_steps as usize,
        pieces: s.pieces as usize,
        energy: s.energy,
        force_residual: s.force_residual,
        area_residual: s.area_residual,
        area_at_floor: s.area_at_floor,
        seconds: s.wall_seconds,
        stages: s.stage_seconds.as_ref().map(stages_from).unwrap_or_default(),
    }
}

/// Wall time by stage, in seconds.
pub fn stage_seconds(c: &StageCounters) -> proto::StageSeconds {
    proto::StageSeconds {
        predict: c.predict.seconds(),
        push: c.push.seconds(),
        relax: c.relax.seconds(),
        evaluate: c.evaluate.seconds(),
        symbolic: c.symbolic.seconds(),
        factorise: c.factorise.seconds(),
        solve: c.solve.seconds(),
        line_search: c.line_search.seconds(),
        topology: c.topology.seconds(),
        pinch_off: c.pinch_off.seconds(),
        seam: c.seam.seconds(),
        forces: c.forces.seconds(),
    }
}

/// The inverse of [`stage_seconds`] (to the nanosecond; negative or non-finite figures as 0).
pub fn stages_from(s: &proto::StageSeconds) -> StageCounters {
    let t = Timer::from_seconds;
    StageCounters {
        predict: t(s.predict),
        push: t(s.push),
        relax: t(s.relax),
        evaluate: t(s.evaluate),
        symbolic: t(s.symbolic),
        factorise: t(s.factorise),
        solve: t(s.solve),
        line_search: t(s.line_search),
        topology: t(s.topology),
        pinch_off: t(s.pinch_off),
        seam: t(s.seam),
        forces: t(s.forces),
    }
}

/// The solver statistics of an iteration.
pub fn solver_stats(r: &IterationRecord) -> proto::SolverStats {
    let t = &r.topology;
    proto::SolverStats {
        iteration: r.iteration as u32,
        newton_steps: r.newton_steps as u32,
        pieces: r.pieces as u32,
        force_residual: r.force_residual,
        area_residual: r.area_residual,
        area_at_floor: r.area_at_floor,
        energy: r.energy,
        t1: t.t1 as u32,
        foot_on: t.foot_on as u32,
        foot_off: t.foot_off as u32,
        pinch_off: t.pinch_off as u32,
        wall_seconds: r.seconds,
        push_pressure_jump: r.push_pressure_jump,
        stage_seconds: Some(stage_seconds(&r.stages)),
    }
}

/// One topological change.
pub fn event(e: &ChangeEvent) -> proto::TopologyEvent {
    let kind = match e.kind {
        ChangeKind::T1 => proto::EventKind::T1,
        ChangeKind::FootOn => proto::EventKind::FootOn,
        ChangeKind::FootOff => proto::EventKind::FootOff,
        ChangeKind::PinchOff => proto::EventKind::PinchOff,
    };
    proto::TopologyEvent {
        kind: kind as i32,
        position: vec2(e.position),
        bubbles: e.bubbles.clone(),
        boundary: e.boundary.map_or(proto::BoundaryKind::Unspecified, boundary_kind) as i32,
    }
}

/// The topological changes of an iteration, `None` if there were none.
pub fn events(iteration: usize, changes: &[ChangeEvent]) -> Option<proto::TopologyEvents> {
    (!changes.is_empty())
        .then(|| proto::TopologyEvents { iteration: iteration as u32, events: changes.iter().map(event).collect() })
}

/// The whole state of a run at a checkpoint iteration.
pub fn checkpoint(state: &FlowState) -> proto::Checkpoint {
    proto::Checkpoint {
        iteration: state.iteration as u32,
        network: Some(network(&state.net)),
        push_offsets: state.push.offsets.clone(),
        push_target: state.push.target,
        multipliers: state.multipliers.values().to_vec(),
        seam_x: state.seam_x,
        history: state
            .history
            .iter()
            .map(|h| proto::PastEquilibrium {
                network: Some(network(&h.net)),
                multipliers: h.multipliers.values().to_vec(),
            })
            .collect(),
    }
}

/// The state a checkpoint holds, its networks in the channel, tension and obstacle of `like`
/// (the prepared flow of the same scene).
pub fn state_from(m: &proto::Checkpoint, like: &Network) -> Result<FlowState, ConvertError> {
    let net = |n: &proto::Network| network_from(n, like.domain, like.gamma, like.obstacle.clone());
    let Some(network) = &m.network else {
        return Err(ConvertError(format!("the checkpoint of iteration {} has no network", m.iteration)));
    };
    Ok(FlowState {
        iteration: m.iteration as usize,
        net: net(network)?,
        push: PushConstraint { offsets: m.push_offsets.clone(), target: m.push_target },
        // A run's multipliers are always pushed (pressures, then mu).
        multipliers: Multipliers::from_values(m.multipliers.clone(), true),
        seam_x: m.seam_x,
        history: m
            .history
            .iter()
            .map(|h| {
                let Some(n) = &h.network else {
                    return Err(ConvertError(format!(
                        "the checkpoint of iteration {}: an earlier equilibrium has no network",
                        m.iteration
                    )));
                };
                Ok(Equilibrium { net: net(n)?, multipliers: Multipliers::from_values(h.multipliers.clone(), true) })
            })
            .collect::<Result<_, _>>()?,
    })
}

/// The channel.
pub fn domain(d: &Domain) -> proto::Domain {
    match d.y {
        YBoundary::Walls { width } => proto::Domain { length: d.lx, width, periodic_y: false },
        YBoundary::Periodic { ly } => proto::Domain { length: d.lx, width: ly, periodic_y: true },
    }
}

/// An obstacle outline's pieces.
pub fn outline(o: &Outline) -> Vec<proto::OutlinePiece> {
    use proto::outline_piece;
    o.pieces()
        .iter()
        .map(|p| proto::OutlinePiece {
            piece: Some(match *p {
                Piece::Segment { from, to } => {
                    outline_piece::Piece::Segment(outline_piece::Segment { from: vec2(from), to: vec2(to) })
                }
                Piece::Arc { centre, radius, start_angle, sweep } => {
                    outline_piece::Piece::Arc(outline_piece::Arc { centre: vec2(centre), radius, start_angle, sweep })
                }
            }),
        })
        .collect()
}
