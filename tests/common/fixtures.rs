//! Hand-built networks for the Evolver cross-checks (no dependence on the generator or the
//! solver). Shared by the integration tests (`common::fixtures`) and `examples/evolver_dump.rs`.
use foamflow::geometry::Vec2;
use foamflow::geometry::arc;
use foamflow::geometry::domain::{self, Domain, Shift, Wall, YBoundary};
use foamflow::network::{Anchor, Boundary, Bubble, Film, Network, Side, Vertex};

/// A film before the bubbles are known.
#[derive(Clone, Copy, Debug)]
pub struct FilmSpec {
    pub ends: [usize; 2],
    pub shift: Shift,
    pub phi: f64,
}

/// Build a network from vertices (in the cell) and films by tracing the faces of the
/// embedded graph (walls included): every face that contains a film becomes a bubble with
/// its current area as target. Panics on an inconsistent embedding.
pub fn from_films(domain: Domain, gamma: f64, vertices: Vec<Vertex>, films: &[FilmSpec]) -> Network {
    // Half-edges: (from, to, shift, direction at `from`, kind).
    #[derive(Clone, Copy)]
    enum Kind {
        Film { film: usize, reversed: bool },
        Wall(Wall),
    }
    struct Half {
        from: usize,
        to: usize,
        shift: Shift,
        angle: f64,
        kind: Kind,
    }
    let mut halves: Vec<Half> = Vec::new();
    let offset = |s: Shift| domain.offset(s);
    for (fi, f) in films.iter().enumerate() {
        let chord = vertices[f.ends[1]].pos + offset(f.shift) - vertices[f.ends[0]].pos;
        let t0 = arc::tangent_at_start(chord, f.phi);
        let t1 = arc::tangent_at_end(chord, f.phi);
        halves.push(Half {
            from: f.ends[0],
            to: f.ends[1],
            shift: f.shift,
            angle: t0.y.atan2(t0.x),
            kind: Kind::Film { film: fi, reversed: false },
        });
        halves.push(Half {
            from: f.ends[1],
            to: f.ends[0],
            shift: domain::neg(f.shift),
            angle: t1.y.atan2(t1.x),
            kind: Kind::Film { film: fi, reversed: true },
        });
    }
    if let YBoundary::Walls { .. } = domain.y {
        for wall in [Wall::Bottom, Wall::Top] {
            let mut on: Vec<usize> =
                (0..vertices.len()).filter(|&v| vertices[v].anchor == Anchor::Wall(wall)).collect();
            on.sort_by(|&a, &b| vertices[a].pos.x.total_cmp(&vertices[b].pos.x));
            for i in 0..on.len() {
                let (a, b) = (on[i], on[(i + 1) % on.len()]);
                let sh = if i + 1 == on.len() { [1, 0] } else { [0, 0] };
                halves.push(Half { from: a, to: b, shift: sh, angle: 0.0, kind: Kind::Wall(wall) });
                halves.push(Half {
                    from: b,
                    to: a,
                    shift: domain::neg(sh),
                    angle: std::f64::consts::PI,
                    kind: Kind::Wall(wall),
                });
            }
        }
    }
    let twin = |h: usize| h ^ 1;
    let mut outgoing: Vec<Vec<usize>> = vec![Vec::new(); vertices.len()];
    for (i, h) in halves.iter().enumerate() {
        outgoing[h.from].push(i);
    }
    for o in outgoing.iter_mut() {
        o.sort_by(|&a, &b| halves[a].angle.total_cmp(&halves[b].angle));
    }
    // Next half-edge around the face on the left: at the end vertex, the first outgoing
    // half-edge clockwise from the twin.
    let next = |h: usize| -> usize {
        let t = twin(h);
        let o = &outgoing[halves[t].from];
        let pos = o.iter().position(|&x| x == t).expect("twin is outgoing");
        o[(pos + o.len() - 1) % o.len()]
    };
    let mut face_of = vec![usize::MAX; halves.len()];
    let mut bubbles: Vec<Bubble> = Vec::new();
    let mut film_bubbles = vec![[usize::MAX; 2]; films.len()];
    let mut faces: Vec<Vec<usize>> = Vec::new();
    for start in 0..halves.len() {
        if face_of[start] != usize::MAX {
            continue;
        }
        let mut cycle = Vec::new();
        let mut h = start;
        loop {
            face_of[h] = faces.len();
            cycle.push(h);
            h = next(h);
            if h == start {
                break;
            }
            assert!(cycle.len() <= halves.len(), "face tracing does not close");
        }
        faces.push(cycle);
    }
    for cycle in faces {
        if !cycle.iter().any(|&h| matches!(halves[h].kind, Kind::Film { .. })) {
            continue; // outside a wall
        }
        let b = bubbles.len();
        let mut sides = Vec::with_capacity(cycle.len());
        for &h in &cycle {
            let hh = &halves[h];
            match hh.kind {
                Kind::Film { film, reversed } => {
                    film_bubbles[film][reversed as usize] = b;
                    sides.push(Side::Film { film, reversed });
                }
                Kind::Wall(wall) => sides.push(Side::Contact {
                    boundary: Boundary::Wall(wall),
                    from: hh.from,
                    to: hh.to,
                    shift: hh.shift,
                }),
            }
        }
        bubbles.push(Bubble { id: b as u64, target_area: 0.0, sides });
    }
    let films = films
        .iter()
        .zip(&film_bubbles)
        .map(|(f, &bubbles)| Film { ends: f.ends, shift: f.shift, phi: f.phi, bubbles })
        .collect();
    let mut net = Network { domain, gamma, vertices, films, bubbles, obstacle: None };
    for b in 0..net.bubbles.len() {
        net.bubbles[b].target_area = net.area(b);
    }
    net
}

/// Deterministic pseudo-random numbers in [-1, 1) (splitmix64).
pub struct Jitter(pub u64);
impl Jitter {
    pub fn sample(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// A "brick wall" foam of `nx` x `ny` cells of size `w` x `h` (topologically a honeycomb:
/// rows staggered by `w/2`, every interior cell a hexagon), between walls (`periodic_y ==
/// false`; boundary cells are pentagons) or on a torus (`periodic_y`, `ny` even). Straight
/// films; `jitter` moves every vertex x by up to `jitter * w` (walls too) and every interior
/// vertex y by up to `jitter * h`, deterministically from `seed`. Targets = current areas.
#[allow(clippy::too_many_arguments)]
pub fn brick_foam(
    nx: usize,
    ny: usize,
    w: f64,
    h: f64,
    periodic_y: bool,
    gamma: f64,
    jitter: f64,
    seed: u64,
) -> Network {
    brick_foam_with_defects(nx, ny, w, h, periodic_y, gamma, jitter, seed, &[])
}

/// [`brick_foam`] with topological defects: for each `(row, col)` the vertical film of that
/// cell's left side is removed and its two ends dissolved (their remaining two films merge),
/// turning two hexagons into one octagon and the cells above and below into pentagons. This
/// disorder gives curved films and pressure differences at equilibrium (a defect-free brick
/// foam relaxes to straight films with equal pressures). Rows must be interior (`0 < row <
/// ny - 1` between walls).
#[allow(clippy::needless_range_loop)]
#[allow(clippy::too_many_arguments)]
pub fn brick_foam_with_defects(
    nx: usize,
    ny: usize,
    w: f64,
    h: f64,
    periodic_y: bool,
    gamma: f64,
    jitter: f64,
    seed: u64,
    merges: &[(usize, usize)],
) -> Network {
    assert!(nx >= 2 && ny >= 1 && (!periodic_y || ny.is_multiple_of(2)));
    let lx = nx as f64 * w;
    let height = ny as f64 * h;
    let domain = Domain {
        lx,
        y: if periodic_y { YBoundary::Periodic { ly: height } } else { YBoundary::Walls { width: height } },
    };
    let mut rng = Jitter(seed);
    let off = |j: usize| if j % 2 == 1 { 0.5 * w } else { 0.0 };
    let mut vertices = Vec::new();
    let mut films = Vec::new();
    // Lines y = l h, l = 0..=ny (l = ny is l = 0 on a torus). On line l, the vertical films of
    // row l-1 (below) end at x = i w + off(l-1) and those of row l start at x = i w + off(l).
    // below[l][i] / above[l][i]: vertex ids at line l.
    let lines = if periodic_y { ny } else { ny + 1 };
    let mut below = vec![vec![usize::MAX; nx]; lines];
    let mut above = vec![vec![usize::MAX; nx]; lines];
    let mut push = |p: Vec2, anchor: Anchor| {
        vertices.push(Vertex { pos: p, anchor });
        vertices.len() - 1
    };
    for l in 0..lines {
        let y = l as f64 * h;
        for i in 0..nx {
            let interior = periodic_y || (l > 0 && l < ny);
            if interior {
                // Both a below and an above vertex, staggered.
                let jb = (l + ny - 1) % ny;
                let xb = i as f64 * w + off(jb) + jitter * w * rng.sample();
                let yb = y + jitter * h * 0.3 * rng.sample();
                below[l][i] = push(Vec2::new(xb, yb), Anchor::Free);
                let xa = i as f64 * w + off(l % ny) + jitter * w * rng.sample();
                let ya = y + jitter * h * 0.3 * rng.sample();
                above[l][i] = push(Vec2::new(xa, ya), Anchor::Free);
            } else if l == 0 {
                let xa = i as f64 * w + off(0) + jitter * w * rng.sample();
                above[l][i] = push(Vec2::new(xa, 0.0), Anchor::Wall(Wall::Bottom));
            } else {
                let xb = i as f64 * w + off(ny - 1) + jitter * w * rng.sample();
                below[l][i] = push(Vec2::new(xb, height), Anchor::Wall(Wall::Top));
            }
        }
    }
    // Wrap into the cell: x may leave [0, lx), y may go below 0 on a torus.
    let mut shifts = vec![[0i32, 0i32]; vertices.len()];
    for (v, s) in vertices.iter_mut().zip(shifts.iter_mut()) {
        *s = domain.wrap_shift(v.pos);
        v.pos -= domain.offset(*s);
    }
    // Films from unwrapped endpoints: shift = (unwrapped offset of b) - (of a) + extra.
    let film = |a: usize, b: usize, extra: Shift| FilmSpec {
        ends: [a, b],
        shift: domain::add(extra, domain::add(shifts[b], domain::neg(shifts[a]))),
        phi: 0.0,
    };
    for j in 0..ny {
        // Vertical films of row j: from above[j][i] up to below[j+1][i].
        let (lt, extra) = if periodic_y && j + 1 == ny { (0, [0, 1]) } else { (j + 1, [0, 0]) };
        for i in 0..nx {
            films.push(film(above[j][i], below[lt][i], extra));
        }
    }
    for l in 0..lines {
        if !(periodic_y || (l > 0 && l < ny)) {
            continue;
        }
        // Along line l, sorted by nominal x: above[l][i] at i w + off(l), below[l][i] at
        // i w + off(l-1); the two offsets differ by w/2.
        let jb = (l + ny - 1) % ny;
        let mut pts: Vec<(f64, usize)> = (0..nx)
            .flat_map(|i| [(i as f64 * w + off(l % ny), above[l][i]), (i as f64 * w + off(jb), below[l][i])])
            .collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        for m in 0..pts.len() {
            let extra = if m + 1 == pts.len() { [1, 0] } else { [0, 0] };
            films.push(film(pts[m].1, pts[(m + 1) % pts.len()].1, extra));
        }
    }
    for &(j, i) in merges {
        assert!(periodic_y || (j > 0 && j + 1 < ny), "defect row {j} touches a wall");
        let target = j * nx + i; // the vertical films come first, row by row
        let (a, b) = (films[target].ends[0], films[target].ends[1]);
        films[target].ends = [usize::MAX, usize::MAX]; // removed below
        for v in [a, b] {
            let at: Vec<usize> = (0..films.len()).filter(|&f| films[f].ends.contains(&v)).collect();
            assert_eq!(at.len(), 2, "dissolved vertex must have two films left");
            // Orient: f0 = u -> v, f1 = v -> t; merged u -> t.
            let into = |f: usize, v: usize| {
                if films[f].ends[1] == v {
                    films[f]
                } else {
                    FilmSpec {
                        ends: [films[f].ends[1], films[f].ends[0]],
                        shift: domain::neg(films[f].shift),
                        phi: -films[f].phi,
                    }
                }
            };
            let f0 = into(at[0], v);
            let out = {
                let r = into(at[1], v);
                FilmSpec { ends: [r.ends[1], r.ends[0]], shift: domain::neg(r.shift), phi: -r.phi }
            };
            films[at[0]] =
                FilmSpec { ends: [f0.ends[0], out.ends[1]], shift: domain::add(f0.shift, out.shift), phi: 0.0 };
            films[at[1]].ends = [usize::MAX, usize::MAX];
        }
    }
    films.retain(|f| f.ends[0] != usize::MAX);
    // Compact the vertices no film uses any more.
    let mut used = vec![false; vertices.len()];
    for f in &films {
        used[f.ends[0]] = true;
        used[f.ends[1]] = true;
    }
    let mut new_id = vec![usize::MAX; vertices.len()];
    let mut kept = Vec::new();
    for (v, &u) in used.iter().enumerate() {
        if u {
            new_id[v] = kept.len();
            kept.push(vertices[v]);
        }
    }
    for f in films.iter_mut() {
        f.ends = [new_id[f.ends[0]], new_id[f.ends[1]]];
    }
    let net = from_films(domain, gamma, kept, &films);
    net.validate().expect("brick foam is a valid network");
    net
}
