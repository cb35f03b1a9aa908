//! Topological changes: T1 neighbour swaps, and contact changes (foot on, foot off) at walls and
//! at the obstacle (docs/physics.md, "Topological changes"). On the obstacle, "along the boundary" is the outline's
//! tangent and positions are set through the arc length.
//!
//! Every change is local: it edits the side cycles of the four bubbles around the film and the
//! ends of the four films next to it, nothing else. Areas are not conserved by the swap itself
//! (the new film is straight and short); the relaxation that follows restores them.
pub mod pinch;

use crate::geometry::Vec2;
use crate::geometry::arc::{cross, rotate};
use crate::network::{Anchor, Boundary, BubbleId, FilmId, Network, Side, Vertex, VertexId};

/// The film created by a T1 is this many times the T1 threshold, so it cannot flip straight back.
pub const NEW_FILM_FACTOR: f64 = 1.5;

/// One topological change, found by [`plan_change`].
enum Change {
    T1(T1Plan),
    FootOn(FootOnPlan),
    FootOff(FootOffPlan),
}

impl Change {
    fn bubbles(&self) -> Vec<BubbleId> {
        match self {
            Change::T1(t) => t.bubbles().to_vec(),
            Change::FootOn(t) => vec![t.l, t.r, t.t],
            Change::FootOff(t) => vec![t.l, t.r, t.t],
        }
    }

    /// The record of this change, made against the network before it is applied.
    fn event(&self, net: &Network) -> ChangeEvent {
        let ids = |bs: &[BubbleId]| bs.iter().map(|&b| net.bubbles[b].id).collect();
        let film_mid = |f: FilmId| in_cell(net, net.vertices[net.films[f].ends[0]].pos + net.chord(f) * 0.5);
        match self {
            Change::T1(t) => ChangeEvent {
                kind: ChangeKind::T1,
                position: film_mid(t.f),
                bubbles: ids(&[t.p, t.q, t.r, t.s]),
                boundary: None,
            },
            Change::FootOn(t) => ChangeEvent {
                kind: ChangeKind::FootOn,
                position: film_mid(t.g),
                bubbles: ids(&[t.t, t.l, t.r]),
                boundary: net.vertices[t.w].anchor.boundary(),
            },
            Change::FootOff(t) => {
                let side = net.bubbles[t.t].sides[t.side];
                let Side::Contact { boundary, from, .. } = side else { unreachable!("planned on a contact") };
                ChangeEvent {
                    kind: ChangeKind::FootOff,
                    position: in_cell(net, net.vertices[from].pos + side_chord(net, side) * 0.5),
                    bubbles: ids(&[t.t, t.l, t.r]),
                    boundary: Some(boundary),
                }
            }
        }
    }
}

/// The kind of a topological change.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChangeKind {
    /// Neighbour swap of a short film between free vertices.
    T1,
    /// A short film's foot slides on to a wall or the obstacle: a bubble gains a contact.
    FootOn,
    /// A short contact comes off its boundary: a bubble loses it.
    FootOff,
    /// A thin bubble cut in two between a film and the obstacle ([`pinch`]).
    PinchOff,
}

/// One topological change, as recorded (`/events`): what, where, and which bubbles (stable ids).
#[derive(Clone, Debug, PartialEq)]
pub struct ChangeEvent {
    pub kind: ChangeKind,
    /// The midpoint of the changed film's or contact's chord just before the change (for a
    /// pinch-off the outline point the film touched), wrapped into the fundamental cell.
    pub position: Vec2,
    /// T1: the two bubbles that lose their contact, then the two that gain one; foot on / off:
    /// the bubble that gains / loses the boundary, then its two neighbours there; pinch-off: the
    /// bubble cut, the new bubble, then the pressing bubble.
    pub bubbles: Vec<u64>,
    /// The boundary concerned (`None` for a T1).
    pub boundary: Option<Boundary>,
}

impl ChangeEvent {
    /// The sorted ids of the bubbles concerned: a change and the one that undoes it (T1 back,
    /// foot on after foot off) have the same set.
    pub fn bubble_set(&self) -> Vec<u64> {
        let mut ids = self.bubbles.clone();
        ids.sort_unstable();
        ids
    }
}

/// What one pass (or a relaxation, an iteration) did: the changes in the order they were made,
/// and their counts by kind. Changes are only added through [`PassCounts::push`], so the counts
/// are always those of `events`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct PassCounts {
    pub t1: usize,
    pub foot_on: usize,
    pub foot_off: usize,
    /// Thin bubbles cut in two between a film and the obstacle ([`pinch`]).
    pub pinch_off: usize,
    #[serde(skip)]
    pub events: Vec<ChangeEvent>,
}

impl PassCounts {
    pub fn total(&self) -> usize {
        self.t1 + self.foot_on + self.foot_off + self.pinch_off
    }

    /// Append a change and count it.
    pub fn push(&mut self, event: ChangeEvent) {
        *match event.kind {
            ChangeKind::T1 => &mut self.t1,
            ChangeKind::FootOn => &mut self.foot_on,
            ChangeKind::FootOff => &mut self.foot_off,
            ChangeKind::PinchOff => &mut self.pinch_off,
        } += 1;
        self.events.push(event);
    }

    pub fn add(&mut self, other: PassCounts) {
        self.t1 += other.t1;
        self.foot_on += other.foot_on;
        self.foot_off += other.foot_off;
        self.pinch_off += other.pinch_off;
        self.events.extend(other.events);
    }
}

/// A point wrapped into the fundamental cell.
pub(crate) fn in_cell(net: &Network, p: Vec2) -> Vec2 {
    p - net.domain.offset(net.domain.wrap_shift(p))
}

/// Something shorter than the threshold: a film, or a bubble's boundary contact.
#[derive(Clone, Copy, Debug)]
enum Short {
    Film(FilmId),
    Contact { bubble: BubbleId, side: usize },
}

/// One pass of topological changes: every film or boundary contact shorter than `t1_length`,
/// shortest first, at most one change per bubble per pass.
pub fn t1_pass(net: &mut Network, t1_length: f64) -> PassCounts {
    t1_pass_except(net, t1_length, &[])
}

/// [`t1_pass`] without the changes among the bubbles of `frozen` (each a sorted list of bubble
/// ids, as [`ChangeEvent::bubble_set`] gives): the changes that a relaxation has seen flip back
/// and forth.
pub fn t1_pass_except(net: &mut Network, t1_length: f64, frozen: &[Vec<u64>]) -> PassCounts {
    let mut short: Vec<(f64, Short)> =
        (0..net.films.len()).map(|f| (net.film_length(f), Short::Film(f))).filter(|&(l, _)| l < t1_length).collect();
    for (bi, b) in net.bubbles.iter().enumerate() {
        for (k, &side) in b.sides.iter().enumerate() {
            if let Side::Contact { .. } = side {
                let l = side_chord(net, side).norm();
                if l < t1_length {
                    short.push((l, Short::Contact { bubble: bi, side: k }));
                }
            }
        }
    }
    apply_pass(net, short, t1_length, frozen)
}

/// Change the given films (T1, or foot-on at a boundary), shortest first, at most one change per
/// bubble: used when a Newton step would turn these films inside out.
pub fn change_films(net: &mut Network, films: &[FilmId], t1_length: f64) -> PassCounts {
    let items = films.iter().map(|&f| (net.film_length(f), Short::Film(f))).collect();
    apply_pass(net, items, t1_length, &[])
}

/// Change the given boundary contacts (bubble, side index: foot off), shortest first, at most one
/// change per bubble: used when a Newton step would push these contacts through zero length.
pub fn change_contacts(net: &mut Network, contacts: &[(BubbleId, usize)], t1_length: f64) -> PassCounts {
    let items = contacts
        .iter()
        .map(|&(bubble, side)| {
            (side_chord(net, net.bubbles[bubble].sides[side]).norm(), Short::Contact { bubble, side })
        })
        .collect();
    apply_pass(net, items, t1_length, &[])
}

fn apply_pass(net: &mut Network, mut short: Vec<(f64, Short)>, t1_length: f64, frozen: &[Vec<u64>]) -> PassCounts {
    let mut counts = PassCounts::default();
    if short.is_empty() {
        return counts;
    }
    short.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Plan everything against the unchanged network first, so that the order of application and
    // the index moves of film removal cannot interfere; then apply the non-overlapping plans.
    let mut touched = vec![false; net.bubbles.len()];
    let mut plans = Vec::new();
    for (_, item) in short {
        let Some(change) = plan_change(net, item) else { continue };
        let bubbles = change.bubbles();
        if bubbles.iter().any(|&b| touched[b]) {
            continue;
        }
        if !frozen.is_empty() && frozen.contains(&bubble_set(net, &bubbles)) {
            continue;
        }
        for b in bubbles {
            touched[b] = true;
        }
        plans.push(change);
    }
    let new_length = NEW_FILM_FACTOR * t1_length;
    // Foot-on removes a film: apply those last, highest film index first, so that the films named
    // by the other plans keep their indices.
    plans.sort_by_key(|c| match c {
        Change::FootOn(p) => (1, usize::MAX - p.g),
        _ => (0, 0),
    });
    for k in 0..plans.len() {
        // Recorded before the change, while the plan's film or contact is still there.
        let event = plans[k].event(net);
        match &plans[k] {
            Change::T1(t) => apply_t1(net, t, new_length),
            Change::FootOn(t) => {
                // The removal moves the last film into the removed one's place: rename it in
                // the plans still to come.
                let (removed, last) = (t.g, net.films.len() - 1);
                apply_foot_on(net, t, new_length);
                for later in &mut plans[k + 1..] {
                    if let Change::FootOn(p) = later {
                        p.rename_film(last, removed);
                    }
                }
            }
            Change::FootOff(t) => apply_foot_off(net, t, new_length),
        }
        counts.push(event);
    }
    counts
}

/// The sorted ids of `bubbles`: what a change and the change undoing it have in common.
fn bubble_set(net: &Network, bubbles: &[BubbleId]) -> Vec<u64> {
    let mut ids: Vec<u64> = bubbles.iter().map(|&b| net.bubbles[b].id).collect();
    ids.sort_unstable();
    ids
}

fn plan_change(net: &Network, item: Short) -> Option<Change> {
    match item {
        Short::Film(f) => {
            let [u, v] = net.films[f].ends;
            match (net.vertices[u].anchor, net.vertices[v].anchor) {
                (Anchor::Free, Anchor::Free) => plan_t1(net, f).map(Change::T1),
                (Anchor::Free, _) | (_, Anchor::Free) => plan_foot_on(net, f).map(Change::FootOn),
                _ => None,
            }
        }
        Short::Contact { bubble, side } => plan_foot_off(net, bubble, side).map(Change::FootOff),
    }
}

/// Chord of a side, unwrapped.
fn side_chord(net: &Network, side: Side) -> Vec2 {
    let d = net.side(side);
    net.vertices[d.to].pos + net.domain.offset(d.shift) - net.vertices[d.from].pos
}

/// The film `f` between free vertices `u` and `v`, with `P` on its left, `Q` on its right, `R` the
/// third bubble at `u`, `S` the third at `v`; `a` (R|P) and `b` (R|Q) meet at `u`, `c` (S|P) and
/// `d` (S|Q) at `v`.
pub struct T1Plan {
    f: FilmId,
    u: VertexId,
    v: VertexId,
    p: BubbleId,
    q: BubbleId,
    r: BubbleId,
    s: BubbleId,
    a: FilmId,
    b: FilmId,
    c: FilmId,
    d: FilmId,
}

impl T1Plan {
    fn bubbles(&self) -> [BubbleId; 4] {
        [self.p, self.q, self.r, self.s]
    }
}

fn other_films_at(net: &Network, vertex: VertexId, f: FilmId) -> Vec<FilmId> {
    (0..net.films.len()).filter(|&g| g != f && net.films[g].ends.contains(&vertex)).collect()
}

/// Work out the bubbles and films around `f`, or `None` when the swap would make an invalid
/// network (a boundary vertex, a bubble left with fewer than three films, or R = S).
pub fn plan_t1(net: &Network, f: FilmId) -> Option<T1Plan> {
    let film = net.films[f];
    let [u, v] = film.ends;
    if u == v || net.vertices[u].anchor != Anchor::Free || net.vertices[v].anchor != Anchor::Free {
        return None;
    }
    let [p, q] = film.bubbles;
    let at_u = other_films_at(net, u, f);
    let at_v = other_films_at(net, v, f);
    if at_u.len() != 2 || at_v.len() != 2 {
        return None;
    }
    let has = |g: FilmId, b: BubbleId| net.films[g].bubbles.contains(&b);
    let (a, b) = if has(at_u[0], p) && has(at_u[1], q) { (at_u[0], at_u[1]) } else { (at_u[1], at_u[0]) };
    let (c, d) = if has(at_v[0], p) && has(at_v[1], q) { (at_v[0], at_v[1]) } else { (at_v[1], at_v[0]) };
    if !(has(a, p) && has(b, q) && has(c, p) && has(d, q)) {
        return None;
    }
    let other = |g: FilmId, x: BubbleId| {
        let [l, r] = net.films[g].bubbles;
        if l == x { r } else { l }
    };
    let (r, s) = (other(a, p), other(c, p));
    if r == s || other(b, q) != r || other(d, q) != s || p == q || [p, q].contains(&r) || [p, q].contains(&s) {
        return None;
    }
    // P and Q each lose a side and must keep at least three (films and contacts).
    if net.bubbles[p].sides.len() <= 3 || net.bubbles[q].sides.len() <= 3 {
        return None;
    }
    Some(T1Plan { f, u, v, p, q, r, s, a, b, c, d })
}

/// Carry out a planned T1; the new film (between R and S) has length `new_length`.
pub fn apply_t1(net: &mut Network, t: &T1Plan, new_length: f64) {
    let pos_u = net.vertices[t.u].pos;
    let chord = net.chord(t.f);
    // Everything is placed in u's periodic frame; v's image there is pos_u + chord.
    let frame_v = pos_u + chord;
    let far_a = far_end(net, t.a, t.u, pos_u);
    let far_b = far_end(net, t.b, t.u, pos_u);
    let far_c = far_end(net, t.c, t.v, frame_v);
    let far_d = far_end(net, t.d, t.v, frame_v);
    let mid = pos_u + chord * 0.5;
    // Left normal of u -> v points into P.
    let n = rotate(chord / chord.norm(), std::f64::consts::FRAC_PI_2);
    let new_u = mid + n * (0.5 * new_length);
    let new_v = mid - n * (0.5 * new_length);
    net.vertices[t.u].pos = new_u;
    net.vertices[t.v].pos = new_v;
    // u' joins a and c; v' joins b and d.
    reattach(net, t.a, t.u, t.u, far_a);
    reattach(net, t.c, t.v, t.u, far_c);
    reattach(net, t.b, t.u, t.v, far_b);
    reattach(net, t.d, t.v, t.v, far_d);
    // The swapped film runs v' -> u' with R on its left.
    net.films[t.f].ends = [t.v, t.u];
    net.films[t.f].shift = [0, 0];
    net.films[t.f].phi = 0.0;
    net.films[t.f].bubbles = [t.r, t.s];
    let fwd = Side::Film { film: t.f, reversed: false };
    let rev = Side::Film { film: t.f, reversed: true };
    remove_side(net, t.p, t.f);
    remove_side(net, t.q, t.f);
    // R: ... b, a ... becomes ... b, f', a ...; S: ... c, d ... becomes ... c, f'~, d ...
    insert_after(net, t.r, t.b, fwd);
    insert_after(net, t.s, t.c, rev);
}

/// Film `g` ended at `old`; make it end at `new` (already placed) with its far end at `far`
/// (unwrapped in the same frame), fixing the periodic shift.
pub(crate) fn reattach(net: &mut Network, g: FilmId, old: VertexId, new: VertexId, far: Vec2) {
    let dom = net.domain;
    let film = net.films[g];
    let f = &mut net.films[g];
    if film.ends[0] == old {
        f.ends[0] = new;
        // chord = pos(ends1) + off(s) - pos_new must equal far - pos_new.
        f.shift = dom.shift_between(far, net.vertices[film.ends[1]].pos);
    } else {
        debug_assert_eq!(film.ends[1], old);
        f.ends[1] = new;
        // chord = pos_new + off(s) - pos(ends0) must equal pos_new - far.
        f.shift = dom.shift_between(net.vertices[film.ends[0]].pos, far);
    }
}

/// Position of film `g`'s other end, unwrapped relative to its end `at` placed at `at_pos`.
fn far_end(net: &Network, g: FilmId, at: VertexId, at_pos: Vec2) -> Vec2 {
    let c = net.chord(g);
    if net.films[g].ends[0] == at { at_pos + c } else { at_pos - c }
}

fn remove_side(net: &mut Network, bubble: BubbleId, f: FilmId) {
    let sides = &mut net.bubbles[bubble].sides;
    if let Some(i) = sides.iter().position(|s| matches!(s, Side::Film { film, .. } if *film == f)) {
        sides.remove(i);
    }
}

fn insert_after(net: &mut Network, bubble: BubbleId, after: FilmId, side: Side) {
    let sides = &mut net.bubbles[bubble].sides;
    let i = sides
        .iter()
        .position(|s| matches!(s, Side::Film { film, .. } if *film == after))
        .expect("T1 plan names a film of this bubble");
    sides.insert(i + 1, side);
}

/// Film `g` from free vertex `v` to boundary vertex `w`; `L` on its left, `R` on its right, `T` the
/// bubble beyond `v` between films `a` (T|L) and `b` (T|R).
pub struct FootOnPlan {
    g: FilmId,
    v: VertexId,
    w: VertexId,
    l: BubbleId,
    r: BubbleId,
    t: BubbleId,
    a: FilmId,
    b: FilmId,
}

impl FootOnPlan {
    /// The plan after film `from` became film `to`.
    fn rename_film(&mut self, from: FilmId, to: FilmId) {
        for f in [&mut self.g, &mut self.a, &mut self.b] {
            if *f == from {
                *f = to;
            }
        }
    }
}

pub fn plan_foot_on(net: &Network, g: FilmId) -> Option<FootOnPlan> {
    let film = net.films[g];
    let (v, w, l, r) = if net.vertices[film.ends[0]].anchor == Anchor::Free {
        (film.ends[0], film.ends[1], film.bubbles[0], film.bubbles[1])
    } else {
        (film.ends[1], film.ends[0], film.bubbles[1], film.bubbles[0])
    };
    if net.vertices[w].anchor.boundary().is_none() || net.vertices[v].anchor != Anchor::Free || v == w {
        return None;
    }
    let at_v = other_films_at(net, v, g);
    if at_v.len() != 2 {
        return None;
    }
    let has = |x: FilmId, b: BubbleId| net.films[x].bubbles.contains(&b);
    let (a, b) = if has(at_v[0], l) && has(at_v[1], r) { (at_v[0], at_v[1]) } else { (at_v[1], at_v[0]) };
    if !(has(a, l) && has(b, r)) || a == b {
        return None;
    }
    let other = |x: FilmId, y: BubbleId| {
        let [p, q] = net.films[x].bubbles;
        if p == y { q } else { p }
    };
    let t = other(a, l);
    if other(b, r) != t || l == r || t == l || t == r {
        return None;
    }
    // L and R each keep at least two films once g is gone.
    if net.film_sides(l) < 3 || net.film_sides(r) < 3 {
        return None;
    }
    Some(FootOnPlan { g, v, w, l, r, t, a, b })
}

/// The foot of `g` slides onto the boundary: `v` and `g` go, `a` and `b` end on the boundary
/// either side of the old foot (`a` on L's side), and the boundary between them becomes T's
/// contact, of length `new_length`.
pub fn apply_foot_on(net: &mut Network, t: &FootOnPlan, new_length: f64) {
    let anchor = net.vertices[t.w].anchor;
    let boundary = anchor.boundary().expect("planned on a boundary");
    let pos_w = net.vertices[t.w].pos;
    // Chord from v to w, and v placed in w's frame.
    let c_vw = if net.films[t.g].ends[0] == t.v { net.chord(t.g) } else { -net.chord(t.g) };
    let frame_v = pos_w - c_vw;
    let far_a = far_end(net, t.a, t.v, frame_v);
    let far_b = far_end(net, t.b, t.v, frame_v);
    let half = 0.5 * new_length;
    // w becomes a's foot (L's side); v becomes b's foot (R's side). Along the boundary towards
    // L: L is on the left of v -> w.
    match anchor {
        Anchor::Obstacle { s } => {
            let outline = net.obstacle.as_ref().expect("obstacle vertices need the obstacle");
            let sign = if cross(c_vw, outline.tangent(s)) > 0.0 { 1.0 } else { -1.0 };
            let s_w = outline.wrap(s + sign * half);
            let s_v = outline.wrap(s - sign * half);
            let (p_w, p_v) = (outline.point(s_w), outline.point(s_v));
            net.vertices[t.w] = Vertex { pos: p_w, anchor: Anchor::Obstacle { s: s_w } };
            net.vertices[t.v] = Vertex { pos: p_v, anchor: Anchor::Obstacle { s: s_v } };
        }
        _ => {
            let along = Vec2::new(if cross(c_vw, Vec2::new(1.0, 0.0)) > 0.0 { 1.0 } else { -1.0 }, 0.0);
            net.vertices[t.w].pos = pos_w + along * half;
            net.vertices[t.v] = Vertex { pos: pos_w - along * half, anchor };
        }
    }
    reattach(net, t.a, t.v, t.w, far_a);
    reattach(net, t.b, t.v, t.v, far_b);
    if matches!(anchor, Anchor::Obstacle { .. }) {
        // A film that now ends on the obstacle keeps the arc it had to its free end; at a tip of
        // high curvature that arc can cut into the outline, a state no step can leave (the line
        // search refuses every film inside the obstacle): it starts straight instead, or as
        // little bent as keeps it clear, and the relaxation after the change bends it again.
        net.bend_clear_of_obstacle(t.a);
        net.bend_clear_of_obstacle(t.b);
    }
    // L's contact started at w: it still does (w moved within its frame). R's contact ended at
    // w: it now ends at v, placed in w's frame, so its shift is unchanged.
    for s in net.bubbles[t.r].sides.iter_mut() {
        if let Side::Contact { to, .. } = s
            && *to == t.w
        {
            *to = t.v;
        }
    }
    remove_side(net, t.l, t.g);
    remove_side(net, t.r, t.g);
    // T: ... b, a ... becomes ... b, contact(v -> w), a ...
    insert_after(net, t.t, t.b, Side::Contact { boundary, from: t.v, to: t.w, shift: [0, 0] });
    remove_film(net, t.g);
}

/// T's contact from `wb` (end of film `b`) to `wa` (start of film `a`) on a wall; `L` is the
/// bubble whose contact starts at `wa`, `R` the one whose contact ends at `wb`.
pub struct FootOffPlan {
    t: BubbleId,
    side: usize,
    wa: VertexId,
    wb: VertexId,
    l: BubbleId,
    r: BubbleId,
    a: FilmId,
    b: FilmId,
}

pub fn plan_foot_off(net: &Network, bubble: BubbleId, side: usize) -> Option<FootOffPlan> {
    let sides = &net.bubbles[bubble].sides;
    let n = sides.len();
    let Side::Contact { from: wb, to: wa, .. } = sides[side] else { return None };
    let (Side::Film { film: b, .. }, Side::Film { film: a, .. }) = (sides[(side + n - 1) % n], sides[(side + 1) % n])
    else {
        return None;
    };
    if a == b || wa == wb {
        return None;
    }
    let other = |x: FilmId| {
        let [p, q] = net.films[x].bubbles;
        if p == bubble { q } else { p }
    };
    let (l, r) = (other(a), other(b));
    if l == r || l == bubble || r == bubble {
        return None;
    }
    // The bubbles beyond must continue along the wall from these feet.
    let starts_at = |bb: BubbleId, v: VertexId| {
        net.bubbles[bb].sides.iter().any(|s| matches!(s, Side::Contact { from, .. } if *from == v))
    };
    let ends_at = |bb: BubbleId, v: VertexId| {
        net.bubbles[bb].sides.iter().any(|s| matches!(s, Side::Contact { to, .. } if *to == v))
    };
    if !starts_at(l, wa) || !ends_at(r, wb) {
        return None;
    }
    // T keeps at least two films.
    if net.film_sides(bubble) < 3 {
        return None;
    }
    Some(FootOffPlan { t: bubble, side, wa, wb, l, r, a, b })
}

/// T leaves the wall: its contact goes, `a` and `b` meet at a new free vertex (the old `wb`) at
/// distance `new_length` from the wall, joined to the wall (at the old `wa`) by a new film that
/// L and R share.
pub fn apply_foot_off(net: &mut Network, t: &FootOffPlan, new_length: f64) {
    let Side::Contact { shift, .. } = net.bubbles[t.t].sides[t.side] else { unreachable!("planned on a contact") };
    let anchor = net.vertices[t.wa].anchor;
    let pos_b = net.vertices[t.wb].pos;
    let pos_a_frame = net.vertices[t.wa].pos + net.domain.offset(shift);
    let far_a = far_end(net, t.a, t.wa, pos_a_frame);
    let far_b = far_end(net, t.b, t.wb, pos_b);
    // Contacts of L (starting at wa) and R (ending at wb): remember their far ends.
    let mid = (pos_b + pos_a_frame) * 0.5;
    // Everything in wb's frame: w (old wa) on the wall at mid, v (old wb) above it.
    let w = t.wa;
    let v = t.wb;
    let r_contact_from = net.bubbles[t.r].sides.iter().find_map(|s| match s {
        Side::Contact { from, to, shift, .. } if *to == t.wb => {
            Some(pos_b - (net.vertices[*to].pos + net.domain.offset(*shift) - net.vertices[*from].pos))
        }
        _ => None,
    });
    let l_contact_to = net.bubbles[t.l].sides.iter().find_map(|s| match s {
        Side::Contact { from, to, shift, .. } if *from == t.wa => {
            Some(pos_a_frame + (net.vertices[*to].pos + net.domain.offset(*shift) - net.vertices[*from].pos))
        }
        _ => None,
    });
    // The new foot at the middle of the contact, the new free vertex `new_length` off the boundary.
    let (foot, off) = match anchor {
        Anchor::Obstacle { s: s_a } => {
            let outline = net.obstacle.as_ref().expect("obstacle vertices need the obstacle");
            let s_b = net.vertices[t.wb].anchor.obstacle_s().expect("both ends on the obstacle");
            // T's contact runs from wb back (clockwise) to wa: the stretch is ccw from s_a to s_b.
            let s_mid = outline.wrap(s_a + 0.5 * (s_b - s_a).rem_euclid(outline.perimeter()));
            net.vertices[w].anchor = Anchor::Obstacle { s: s_mid };
            (outline.point(s_mid), outline.normal(s_mid))
        }
        Anchor::Wall(wall) => {
            let inward = Vec2::new(0.0, if wall == crate::geometry::domain::Wall::Bottom { 1.0 } else { -1.0 });
            (Vec2::new(mid.x, net.domain.wall_y(wall)), inward)
        }
        Anchor::Free => unreachable!("planned on a contact"),
    };
    net.vertices[w].pos = foot;
    net.vertices[v] = Vertex { pos: foot + off * new_length, anchor: Anchor::Free };
    reattach(net, t.a, t.wa, v, far_a);
    reattach(net, t.b, t.wb, v, far_b);
    let dom = net.domain;
    let pos_w = net.vertices[w].pos;
    // L's contact now runs from w; R's now ends at w.
    for s in net.bubbles[t.l].sides.iter_mut() {
        if let Side::Contact { from, to, shift, .. } = s
            && *from == t.wa
        {
            *shift = dom.shift_between(l_contact_to.expect("L continues along the wall"), net.vertices[*to].pos);
            *from = w;
        }
    }
    for s in net.bubbles[t.r].sides.iter_mut() {
        if let Side::Contact { from, to, shift, .. } = s
            && *to == t.wb
        {
            let start = r_contact_from.expect("R arrives along the wall");
            // pos(from) + chord = pos_w with chord = pos_w + off(s) - pos(from) unwrapped.
            *shift = dom.shift_between(net.vertices[*from].pos + (pos_w - start), pos_w);
            *to = w;
        }
    }
    // New film v -> w with L on its left.
    let g = net.films.len();
    net.films.push(crate::network::Film { ends: [v, w], shift: [0, 0], phi: 0.0, bubbles: [t.l, t.r] });
    net.bubbles[t.t].sides.remove(t.side);
    // L: ... a, contact(w -> ...) ... becomes ... a, g, contact ...; R: ... contact(-> w), b ...
    // becomes ... contact, g~, b ...
    insert_after(net, t.l, t.a, Side::Film { film: g, reversed: false });
    let rs = &mut net.bubbles[t.r].sides;
    let i = rs.iter().position(|s| matches!(s, Side::Film { film, .. } if *film == t.b)).expect("R borders b");
    rs.insert(i, Side::Film { film: g, reversed: true });
}

/// Remove film `g` (no longer referenced by any bubble): the last film takes its index.
pub(crate) fn remove_film(net: &mut Network, g: FilmId) {
    let last = net.films.len() - 1;
    net.films.swap_remove(g);
    if g == last {
        return;
    }
    for b in net.films[g].bubbles {
        for s in net.bubbles[b].sides.iter_mut() {
            if let Side::Film { film, .. } = s
                && *film == last
            {
                *film = g;
            }
        }
    }
}
