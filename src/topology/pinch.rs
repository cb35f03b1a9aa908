//! Pinch-off: a thin bubble lying along the obstacle, pressed between it and a film of a
//! neighbour, is cut in two where the film touches the obstacle.
//!
//! Before: the film `f` (between the pressed bubble `T` and its neighbour `U`) runs from `p` to
//! `q` as `T` sees it, and touches the outline at `X`, inside `T`'s contact from `wa` (larger
//! arc length) down to `wb`. After: two new obstacle vertices `w_A`, `w_B` either side of `X`;
//! `f` becomes the film `w_A -> q`, a new film `g` runs `p -> w_B`, `U` touches the obstacle from
//! `w_A` to `w_B`, and `T` splits into `T` (`q ... wa`, contact `wa -> w_A`, `f`) and a new bubble
//! `T'` (`wb ... p`, `g`, contact `w_B -> wb`). The two parts share `T`'s target area in
//! proportion to their areas at the cut, so the total is unchanged; the relaxation after it
//! restores every area.
use crate::geometry::Vec2;
use crate::geometry::arc::{point_at, rotate};
use crate::network::{Anchor, Boundary, Bubble, BubbleId, Film, FilmId, Network, Side, Vertex};
use crate::topology::{ChangeEvent, ChangeKind};

/// Samples along a film when looking for where it touches the obstacle.
const SAMPLES: usize = 32;

/// A film that comes within `gap` of the obstacle between two free vertices: the film, the arc
/// length of the nearest outline point, the film's image offset (periods) nearest the obstacle,
/// and the distance.
#[derive(Clone, Copy, Debug)]
pub struct PinchCandidate {
    pub film: FilmId,
    pub s: f64,
    pub image: [i32; 2],
    pub distance: f64,
}

/// Films between free vertices closer than `gap` to the obstacle, nearest first.
pub fn pinch_candidates(net: &Network, gap: f64) -> Vec<PinchCandidate> {
    let Some(outline) = &net.obstacle else { return Vec::new() };
    let (lo, hi) = outline.bounds();
    let ny = if net.domain.is_periodic_y() { 1 } else { 0 };
    let mut out = Vec::new();
    for (fi, f) in net.films.iter().enumerate() {
        if f.ends.iter().any(|&v| net.vertices[v].anchor != Anchor::Free) {
            continue;
        }
        let chord = net.chord(fi);
        for i in -1..=1 {
            for j in -ny..=ny {
                let a = net.vertices[f.ends[0]].pos + net.domain.offset([i, j]);
                let pts: Vec<Vec2> =
                    (0..=SAMPLES).map(|k| a + point_at(chord, f.phi, k as f64 / SAMPLES as f64)).collect();
                let near = |p: &Vec2| p.x > lo.x - gap && p.x < hi.x + gap && p.y > lo.y - gap && p.y < hi.y + gap;
                if !pts.iter().any(near) {
                    continue;
                }
                // Interior samples only: the ends are free vertices, kept off the obstacle anyway.
                let best = pts[1..SAMPLES]
                    .iter()
                    .map(|&p| (outline.signed_distance(p), p))
                    .min_by(|x, y| x.0.total_cmp(&y.0))
                    .expect("interior samples");
                if best.0 < gap {
                    out.push(PinchCandidate { film: fi, s: outline.project(best.1), image: [i, j], distance: best.0 });
                }
            }
        }
    }
    out.sort_by(|a, b| a.distance.total_cmp(&b.distance));
    out
}

/// A pinch-off done: the pinched bubble's index, the new bubble's (the last), and the record.
#[derive(Clone, Debug)]
pub struct Pinched {
    pub parent: BubbleId,
    pub new: BubbleId,
    pub event: ChangeEvent,
}

/// Cut the bubble pressed between candidate `c`'s film and the obstacle (see the module docs);
/// the new obstacle vertices are `new_length` apart. `None`, with the network unchanged, when the
/// geometry is not a pinch (the film's obstacle side has no contact around the touching point) or
/// the cut would leave an invalid network.
pub fn pinch_off(net: &mut Network, c: &PinchCandidate, new_length: f64) -> Option<Pinched> {
    let before = net.clone();
    let done = try_pinch_off(net, c, new_length);
    // The cut film and the new one start straight; along a curved outline such a chord can cut
    // into the obstacle, a state no step can leave: they bend clear of it, or there is no pinch.
    let clear = |net: &mut Network| {
        let g = net.films.len() - 1;
        net.bend_clear_of_obstacle(c.film) && net.bend_clear_of_obstacle(g)
    };
    let Some((parent, new)) = done.filter(|_| net.validate().is_ok() && clear(net)) else {
        *net = before;
        return None;
    };
    // The film keeps the pressing bubble on its right (see `try_pinch_off`).
    let pressing = net.films[c.film].bubbles[1];
    let touch = before.obstacle.as_ref().map_or(Vec2::zeros(), |o| o.point(c.s));
    let event = ChangeEvent {
        kind: ChangeKind::PinchOff,
        position: crate::topology::in_cell(net, touch),
        bubbles: [parent, new, pressing].iter().map(|&b| net.bubbles[b].id).collect(),
        boundary: Some(Boundary::Obstacle),
    };
    Some(Pinched { parent, new, event })
}

fn try_pinch_off(net: &mut Network, c: &PinchCandidate, new_length: f64) -> Option<(BubbleId, BubbleId)> {
    let outline = net.obstacle.clone()?;
    let per = outline.perimeter();
    let film = net.films[c.film];
    let a0 = net.vertices[film.ends[0]].pos + net.domain.offset(c.image);
    let chord = net.chord(c.film);
    let a1 = a0 + chord;
    // Which side of the film the obstacle is on: compare the film's left normal at the touching
    // point with the outline's inward normal there.
    let x = outline.point(c.s);
    let t = (0..SAMPLES)
        .map(|k| k as f64 / SAMPLES as f64)
        .min_by(|&s, &u| {
            let d = |v: f64| (a0 + point_at(chord, film.phi, v) - x).norm();
            d(s).total_cmp(&d(u))
        })
        .unwrap_or(0.5);
    let (y0, y1) = (point_at(chord, film.phi, (t - 0.01).max(0.0)), point_at(chord, film.phi, (t + 0.01).min(1.0)));
    let left = rotate(y1 - y0, std::f64::consts::FRAC_PI_2);
    let obstacle_on_left = left.dot(&-outline.normal(c.s)) > 0.0;
    let (t_bubble, u_bubble) =
        if obstacle_on_left { (film.bubbles[0], film.bubbles[1]) } else { (film.bubbles[1], film.bubbles[0]) };
    if t_bubble == u_bubble {
        return None;
    }
    // T traverses the film from p to q (forward when T is its left bubble).
    let (p, q, p_img, q_img) =
        if obstacle_on_left { (film.ends[0], film.ends[1], a0, a1) } else { (film.ends[1], film.ends[0], a1, a0) };
    let sides = net.bubbles[t_bubble].sides.clone();
    let n = sides.len();
    let i_f = sides.iter().position(|s| matches!(s, Side::Film { film: f, .. } if *f == c.film))?;
    // T's obstacle contact whose stretch (ccw from wb to wa) holds the touching point, with room
    // for the two new vertices.
    let half = 0.5 * new_length;
    let i_c = (0..n).find(|&k| match sides[k] {
        Side::Contact { boundary: Boundary::Obstacle, from, to, .. } => {
            let (sa, sb) = (net.vertices[from].anchor.obstacle_s(), net.vertices[to].anchor.obstacle_s());
            match (sa, sb) {
                (Some(sa), Some(sb)) => {
                    let len = (sa - sb).rem_euclid(per);
                    let at = (c.s - sb).rem_euclid(per);
                    at > half && at < len - half
                }
                _ => false,
            }
        }
        _ => false,
    })?;
    let Side::Contact { from: wa, to: wb, .. } = sides[i_c] else { unreachable!("found above") };
    let (s_a, s_b) = (outline.wrap(c.s + half), outline.wrap(c.s - half));
    let w_a = net.vertices.len();
    let w_b = w_a + 1;
    net.vertices.push(Vertex { pos: outline.point(s_a), anchor: Anchor::Obstacle { s: s_a } });
    net.vertices.push(Vertex { pos: outline.point(s_b), anchor: Anchor::Obstacle { s: s_b } });
    let t_new = net.bubbles.len();
    // f becomes w_A -> q (T on its left, U on its right); g runs p -> w_B (T' left, U right).
    let dom = net.domain;
    let pos_p = net.vertices[p].pos;
    let pos_q = net.vertices[q].pos;
    net.films[c.film] =
        Film { ends: [w_a, q], shift: dom.shift_between(q_img, pos_q), phi: 0.0, bubbles: [t_bubble, u_bubble] };
    let g = net.films.len();
    net.films.push(Film {
        ends: [p, w_b],
        shift: dom.shift_between(pos_p, p_img),
        phi: 0.0,
        bubbles: [t_new, u_bubble],
    });
    // The two cycles of T.
    let run = |from: usize, to: usize| -> Vec<Side> {
        let mut out = Vec::new();
        let mut k = from % n;
        while k != to % n {
            out.push(sides[k]);
            k = (k + 1) % n;
        }
        out
    };
    let mut t1 = run(i_f + 1, i_c);
    t1.push(Side::Contact { boundary: Boundary::Obstacle, from: wa, to: w_a, shift: [0, 0] });
    t1.push(Side::Film { film: c.film, reversed: false });
    let mut t2 = run(i_c + 1, i_f);
    t2.push(Side::Film { film: g, reversed: false });
    t2.push(Side::Contact { boundary: Boundary::Obstacle, from: w_b, to: wb, shift: [0, 0] });
    if t1.len() < 3 || t2.len() < 3 {
        return None;
    }
    // T's films that now belong to T'.
    for s in &t2 {
        if let Side::Film { film: h, reversed } = *s
            && h != g
        {
            net.films[h].bubbles[reversed as usize] = t_new;
        }
    }
    // U: the film q -> p becomes q -> w_A, contact w_A -> w_B, w_B -> p.
    let u_sides = &mut net.bubbles[u_bubble].sides;
    let i_u = u_sides.iter().position(|s| matches!(s, Side::Film { film: f, .. } if *f == c.film))?;
    u_sides.splice(
        i_u..=i_u,
        [
            Side::Film { film: c.film, reversed: true },
            Side::Contact { boundary: Boundary::Obstacle, from: w_a, to: w_b, shift: [0, 0] },
            Side::Film { film: g, reversed: true },
        ],
    );
    let target = net.bubbles[t_bubble].target_area;
    let id = net.bubbles.iter().map(|b| b.id).max().unwrap_or(0) + 1;
    net.bubbles[t_bubble].sides = t1;
    net.bubbles.push(Bubble { id, target_area: 0.0, sides: t2 });
    let (area_1, area_2) = (net.area(t_bubble), net.area(t_new));
    if !(area_1 > 0.0 && area_2 > 0.0) {
        return None;
    }
    net.bubbles[t_bubble].target_area = target * area_1 / (area_1 + area_2);
    net.bubbles[t_new].target_area = target - net.bubbles[t_bubble].target_area;
    Some((t_bubble, t_new))
}
