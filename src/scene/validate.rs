//! The checks of a parsed scene: every impossible value, named by its key path, with the reason.

use super::{
    Areas, CHANNEL_EXTENT, ELLIPSE_TOLERANCE, MAX_AREA_RATIO, MAX_BUBBLES, MAX_ELLIPSE_ASPECT, MAX_GROWTH_STEPS,
    MAX_INCIDENCE_DEGREES, MAX_LLOYD_STEPS, MAX_SPREAD, Obstacle, ObstacleShape, Scene,
};
use crate::geometry::Vec2;
use crate::geometry::outline::{self, Outline};
use std::fmt;

/// One impossible value in a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// Dotted key path, e.g. `foam.bubbles`.
    pub key: String,
    /// The value as written in the scene.
    pub value: String,
    /// What is wrong with it.
    pub reason: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: {}", self.key, self.value, self.reason)
    }
}

/// A number as a reader wants it in a message: plain digits for ordinary magnitudes, the
/// shortest exponent form for huge and tiny ones (`1e300`, not 301 digits).
fn num(x: f64) -> String {
    if x == 0.0 || !x.is_finite() || (1e-4..1e6).contains(&x.abs()) { x.to_string() } else { format!("{x:e}") }
}

struct Checker {
    problems: Vec<Problem>,
}

impl Checker {
    fn fail(&mut self, key: &str, value: impl fmt::Display, reason: &str) {
        self.problems.push(Problem { key: key.to_string(), value: value.to_string(), reason: reason.to_string() });
    }

    fn positive(&mut self, key: &str, x: f64) {
        if !(x.is_finite() && x > 0.0) {
            self.fail(key, num(x), "must be a finite positive number");
        }
    }

    fn at_least(&mut self, key: &str, x: f64, min: f64) {
        if !(x.is_finite() && x >= min) {
            self.fail(key, num(x), &format!("must be a finite number at least {}", num(min)));
        }
    }

    /// `min <= x <= max`; `why` (if not empty) says where the limits come from.
    fn between(&mut self, key: &str, x: f64, [min, max]: [f64; 2], why: &str) {
        if !(x >= min && x <= max) {
            let why = if why.is_empty() { String::new() } else { format!(" ({why})") };
            self.fail(key, num(x), &format!("must be between {} and {}{why}", num(min), num(max)));
        }
    }
}

impl Scene {
    /// Every impossible value of the scene, in key order; empty when the scene is usable.
    pub fn validate(&self) -> Vec<Problem> {
        let mut c = Checker { problems: Vec::new() };
        let extent = "beyond these the solver's fixed tolerances and its products of lengths fail; rescale the \
                      scene's length unit";
        for (key, x) in [("channel.length", self.channel.length), ("channel.width", self.channel.width)] {
            if x.is_finite() && x > 0.0 {
                c.between(key, x, CHANNEL_EXTENT, extent);
            } else {
                c.positive(key, x);
            }
        }

        let foam = &self.foam;
        if foam.bubbles < 2 {
            c.fail("foam.bubbles", foam.bubbles, "need at least 2 bubbles");
        } else if foam.bubbles > MAX_BUBBLES {
            c.fail("foam.bubbles", foam.bubbles, &format!("at most {MAX_BUBBLES} bubbles are supported"));
        }
        if foam.lloyd_steps > MAX_LLOYD_STEPS {
            c.fail("foam.lloyd_steps", foam.lloyd_steps, &format!("at most {MAX_LLOYD_STEPS} Lloyd steps"));
        }
        c.positive("foam.gamma", foam.gamma);
        match foam.areas {
            Areas::Monodisperse {} => {}
            Areas::Polydisperse { spread } => c.between("foam.areas.spread", spread, [0.0, MAX_SPREAD], ""),
            Areas::Bidisperse { ratio, large_fraction } => {
                c.between("foam.areas.ratio", ratio, [1.0, MAX_AREA_RATIO], "");
                if !(large_fraction > 0.0 && large_fraction < 1.0) {
                    c.fail("foam.areas.large_fraction", num(large_fraction), "must be strictly between 0 and 1");
                }
            }
        }

        if let Some(s) = &self.solver {
            c.positive("solver.force_tolerance", s.force_tolerance);
            c.positive("solver.area_tolerance", s.area_tolerance);
            if s.max_newton_steps < 1 {
                c.fail("solver.max_newton_steps", s.max_newton_steps, "need at least 1 Newton step");
            }
        }
        if let Some(t) = &self.topology {
            c.at_least("topology.t1_length", t.t1_length, 0.0);
        }
        if let Some(run) = &self.run {
            if run.iterations < 1 {
                c.fail("run.iterations", run.iterations, "need at least 1 iteration");
            }
            if run.transient >= run.iterations {
                c.fail(
                    "run.transient",
                    run.transient,
                    &format!("must be below run.iterations = {} (some iterations must be averaged)", run.iterations),
                );
            }
            c.positive("run.area_step", run.area_step);
        }
        if let Some(r) = &self.recording {
            let mut seen = Vec::new();
            for t in &r.topics {
                if seen.contains(t) {
                    c.fail("recording.topics", format!("{:?}", t.name().trim_start_matches('/')), "is listed twice");
                }
                seen.push(*t);
            }
            if r.frame_every < 1 {
                c.fail("recording.frame_every", r.frame_every, "must be at least 1");
            }
            if r.checkpoint_every < 1 {
                c.fail("recording.checkpoint_every", r.checkpoint_every, "must be at least 1");
            }
        }
        if let Some(obstacle) = &self.obstacle {
            // The outline is only built when the channel and foam are sound (it needs A_b).
            let channel_ok = c.problems.is_empty();
            self.check_obstacle(&mut c, obstacle, channel_ok);
        }
        c.problems
    }

    /// Checks of `[obstacle]`: each shape parameter by its key, then the outline itself (built at
    /// its real size) and its fit in the channel.
    fn check_obstacle(&self, c: &mut Checker, obstacle: &Obstacle, channel_ok: bool) {
        let before = c.problems.len();
        match &obstacle.shape {
            ObstacleShape::Circle {} | ObstacleShape::HorizontalStadium {} | ObstacleShape::VerticalStadium {} => {}
            ObstacleShape::RoundedSquare { corner_fraction }
            | ObstacleShape::Diamond { corner_fraction }
            | ObstacleShape::DiamondCircle { corner_fraction } => {
                if !(*corner_fraction > 0.0 && *corner_fraction < 0.5) {
                    c.fail(
                        "obstacle.shape.corner_fraction",
                        num(*corner_fraction),
                        "must be strictly between 0 and 0.5",
                    );
                }
            }
            ObstacleShape::SymmetricAerofoil { r1, r2, l } => {
                c.positive("obstacle.shape.r1", *r1);
                c.positive("obstacle.shape.r2", *r2);
                c.positive("obstacle.shape.l", *l);
                if *l > 0.0 && *l <= (r1 - r2).abs() {
                    c.fail(
                        "obstacle.shape.l",
                        num(*l),
                        &format!(
                            "must exceed |r1 - r2| = {} (else one circle contains the other)",
                            num((r1 - r2).abs())
                        ),
                    );
                }
            }
            ObstacleShape::AsymmetricAerofoil { r1, r2, theta1_degrees } => {
                c.positive("obstacle.shape.r1", *r1);
                c.positive("obstacle.shape.r2", *r2);
                if !(*theta1_degrees > 0.0 && *theta1_degrees < 180.0) {
                    c.fail("obstacle.shape.theta1_degrees", num(*theta1_degrees), "must be strictly between 0 and 180");
                }
            }
            ObstacleShape::FlatBottomedAerofoil { leading, trailing, upper, height } => {
                c.positive("obstacle.shape.leading", *leading);
                c.positive("obstacle.shape.trailing", *trailing);
                c.positive("obstacle.shape.upper", *upper);
                c.positive("obstacle.shape.height", *height);
            }
            ObstacleShape::RoundedPolygon { corners, radius } => {
                if corners.len() < 3 {
                    c.fail("obstacle.shape.corners", format!("{corners:?}"), "need at least 3 corners");
                }
                if let Some(bad) = corners.iter().find(|p| !(p[0].is_finite() && p[1].is_finite())) {
                    c.fail("obstacle.shape.corners", format!("{bad:?}"), "every coordinate must be finite");
                }
                c.positive("obstacle.shape.radius", *radius);
            }
            ObstacleShape::Ellipse { aspect, tolerance } => {
                c.between(
                    "obstacle.shape.aspect",
                    *aspect,
                    [1.0, MAX_ELLIPSE_ASPECT],
                    "more elongated ellipses are not built for every tolerance",
                );
                c.between("obstacle.shape.tolerance", *tolerance, ELLIPSE_TOLERANCE, "");
            }
            ObstacleShape::Custom { pieces } => {
                if pieces.is_empty() {
                    c.fail("obstacle.shape.pieces", "[]", "need at least one piece");
                }
            }
        }
        c.positive("obstacle.area_ratio", obstacle.area_ratio);
        if let Some(centre) = obstacle.centre
            && !(centre[0].is_finite() && centre[1].is_finite())
        {
            c.fail("obstacle.centre", format!("{centre:?}"), "both coordinates must be finite");
        }
        c.between(
            "obstacle.incidence_degrees",
            obstacle.incidence_degrees,
            [-MAX_INCIDENCE_DEGREES, MAX_INCIDENCE_DEGREES],
            "one full turn either way",
        );
        if obstacle.growth_steps < 1 {
            c.fail("obstacle.growth_steps", obstacle.growth_steps, "need at least 1 growth step");
        } else if obstacle.growth_steps > MAX_GROWTH_STEPS {
            c.fail("obstacle.growth_steps", obstacle.growth_steps, &format!("at most {MAX_GROWTH_STEPS} growth steps"));
        }
        if !channel_ok || c.problems.len() > before {
            return;
        }

        let spec = self.obstacle_spec(obstacle);
        let (length, width) = (self.channel.length, self.channel.width);
        let inside =
            |p: Vec2, margin: f64| p.x > margin && p.x < length - margin && p.y > margin && p.y < width - margin;
        if !inside(spec.centre, 0.0) {
            let value = format!("[{}, {}]", num(spec.centre.x), num(spec.centre.y));
            let reason = format!("must lie inside the channel (0, {}) x (0, {})", num(length), num(width));
            c.fail("obstacle.centre", value, &reason);
            return;
        }
        let area = obstacle.area_ratio * self.mean_bubble_area();
        let Some(outline) = self.build_outline(c, obstacle, area, spec.centre) else { return };
        // Films need room between the obstacle and a wall, and the outline must lie inside one
        // period in x (and in y on a torus): at least one T1 length on every side.
        let margin = self.solver_options().t1_length;
        let (lo, hi) = outline.bounds();
        if !(inside(lo, margin) && inside(hi, margin)) {
            c.fail(
                "obstacle.area_ratio",
                num(obstacle.area_ratio),
                &format!(
                    "the obstacle (x from {:.6} to {:.6}, y from {:.6} to {:.6}, centre [{}, {}]) does not fit inside \
                     the channel (0, {}) x (0, {}) with a margin of topology.t1_length = {}: lower \
                     obstacle.area_ratio or move obstacle.centre",
                    lo.x,
                    hi.x,
                    lo.y,
                    hi.y,
                    num(spec.centre.x),
                    num(spec.centre.y),
                    num(length),
                    num(width),
                    num(margin)
                ),
            );
        }
    }

    /// The outline of `obstacle` at its real `area` and `centre`, or the problem that stops it,
    /// blamed on its cause: the shape if it cannot be built even at unit area about the origin,
    /// else its area (too small or too large for its place in double precision).
    fn build_outline(&self, c: &mut Checker, obstacle: &Obstacle, area: f64, centre: Vec2) -> Option<Outline> {
        let shape = obstacle.shape.to_shape();
        let incidence = obstacle.incidence_degrees.to_radians();
        let e = match outline::build(&shape, area, centre, incidence) {
            Ok(o) => return Some(o),
            Err(e) => e,
        };
        if let Err(e) = outline::build(&shape, 1.0, Vec2::zeros(), incidence) {
            c.fail("obstacle.shape", shape_value(&obstacle.shape), &format!("cannot build the outline: {e}"));
        } else {
            c.fail(
                "obstacle.area_ratio",
                num(obstacle.area_ratio),
                &format!(
                    "the outline builds at unit area but not at area_ratio * A_b = {} (A_b = {}) about [{}, {}]: {e}",
                    num(area),
                    num(self.mean_bubble_area()),
                    num(centre.x),
                    num(centre.y)
                ),
            );
        }
        None
    }
}

/// A shape as written in a scene (an inline TOML table), for messages.
fn shape_value(shape: &ObstacleShape) -> String {
    match toml::Value::try_from(shape) {
        Ok(toml::Value::Table(t)) => {
            let mut items = vec![format!("kind = \"{}\"", shape.kind())];
            items.extend(t.iter().filter(|(k, _)| *k != "kind").map(|(k, v)| format!("{k} = {v}")));
            format!("{{ {} }}", items.join(", "))
        }
        _ => format!("{{ kind = \"{}\" }}", shape.kind()),
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{MINIMAL, err, parse};
    use super::*;
    use crate::geometry::outline::Shape;

    /// A custom outline builds when it is valid; its defects are errors naming the key and the
    /// piece.
    #[test]
    fn custom_outlines_are_validated() {
        let scene = |pieces: &str| {
            format!(
                "[channel]\nlength = 1.0\nwidth = 0.8\n[foam]\nbubbles = 300\n[obstacle]\narea_ratio = 4.0\n\
                 shape = {{ kind = \"custom\", pieces = [{pieces}] }}\n"
            )
        };
        let seg = |a: [f64; 2], b: [f64; 2]| format!("{{ segment = {{ from = {a:?}, to = {b:?} }} }}");
        let arc = |c: [f64; 2], start: f64, sweep: f64| {
            format!(
                "{{ arc = {{ centre = {c:?}, radius = 1.0, start_degrees = {start:?}, sweep_degrees = {sweep:?} }} }}"
            )
        };
        // A capsule (a horizontal stadium of side 2): bottom, right cap, top, left cap.
        let capsule = [
            seg([-1.0, -1.0], [1.0, -1.0]),
            arc([1.0, 0.0], -90.0, 180.0),
            seg([1.0, 1.0], [-1.0, 1.0]),
            arc([-1.0, 0.0], 90.0, 180.0),
        ];
        let spec = parse(&scene(&capsule.join(", "))).unwrap().flow_spec();
        let o = spec.obstacle.unwrap();
        let built = outline::build(&o.shape, 0.01, o.centre, o.incidence).unwrap();
        let stadium = outline::build(&Shape::HorizontalStadium, 0.01, o.centre, o.incidence).unwrap();
        // The same shape as the named stadium (perimeter to rounding).
        assert!((built.perimeter() - stadium.perimeter()).abs() < 1e-12 * stadium.perimeter());
        // A "D" (flat side and half circle) has corners: not tangent-continuous.
        let d = [seg([0.0, 1.0], [0.0, -1.0]), arc([0.0, 0.0], -90.0, 180.0)].join(", ");
        let e = err(&scene(&d));
        assert!(e.contains("obstacle.shape") && e.contains("piece"), "{e}");
        // Not closed: the capsule without its left cap.
        let e = err(&scene(&capsule[..3].join(", ")));
        assert!(e.contains("obstacle.shape") && e.contains("piece"), "{e}");
        // Clockwise: the capsule run backwards is an error too.
        let backwards = [
            arc([-1.0, 0.0], 270.0, -180.0),
            seg([-1.0, 1.0], [1.0, 1.0]),
            arc([1.0, 0.0], 90.0, -180.0),
            seg([1.0, -1.0], [-1.0, -1.0]),
        ];
        let e = err(&scene(&backwards.join(", ")));
        assert!(e.contains("obstacle.shape"), "{e}");
        // Too long for the channel (a_r = 250 of 300 bubbles in a 1 x 0.8 channel: 1.2 long).
        let e = err(&scene(&capsule.join(", ")).replace("area_ratio = 4.0", "area_ratio = 250.0"));
        assert!(e.contains("obstacle"), "{e}");
    }

    #[test]
    fn impossible_values_are_named_with_their_key_path() {
        let cases: Vec<(String, &str)> = vec![
            (
                "[channel]\nlength = 1.0\nwidth = 0.8\n[foam]\nbubbles = 1\n".into(),
                "foam.bubbles = 1: need at least 2 bubbles",
            ),
            ("[channel]\nlength = 0.0\nwidth = 0.8\n[foam]\nbubbles = 3\n".into(), "channel.length = 0:"),
            ("[channel]\nlength = 1.0\nwidth = -0.8\n[foam]\nbubbles = 3\n".into(), "channel.width = -0.8:"),
            ("[channel]\nlength = nan\nwidth = 0.8\n[foam]\nbubbles = 3\n".into(), "channel.length = NaN:"),
            ("[channel]\nlength = inf\nwidth = 0.8\n[foam]\nbubbles = 3\n".into(), "channel.length = inf:"),
            (format!("{MINIMAL}gamma = 0\n"), "foam.gamma = 0:"),
            (format!("{MINIMAL}lloyd_steps = 1000000000\n"), "foam.lloyd_steps = 1000000000: at most 100 Lloyd steps"),
            (format!("{MINIMAL}bubbles = 2000000\n").replace("bubbles = 30\n", ""), "foam.bubbles = 2000000:"),
            (format!("{MINIMAL}areas = {{ kind = \"polydisperse\", spread = -0.1 }}\n"), "foam.areas.spread = -0.1:"),
            (
                format!("{MINIMAL}areas = {{ kind = \"bidisperse\", ratio = 0.5, large_fraction = 0.1 }}\n"),
                "foam.areas.ratio = 0.5:",
            ),
            (
                format!("{MINIMAL}areas = {{ kind = \"bidisperse\", ratio = 10, large_fraction = 1 }}\n"),
                "foam.areas.large_fraction = 1:",
            ),
            (format!("{MINIMAL}[solver]\nforce_tolerance = 0\n"), "solver.force_tolerance = 0:"),
            (format!("{MINIMAL}[solver]\narea_tolerance = -1e-3\n"), "solver.area_tolerance = -0.001:"),
            (format!("{MINIMAL}[solver]\nmax_newton_steps = 0\n"), "solver.max_newton_steps = 0:"),
            (format!("{MINIMAL}[topology]\nt1_length = -1e-3\n"), "topology.t1_length = -0.001:"),
        ];
        for (text, expected) in cases {
            let e = err(&text);
            assert!(e.contains(expected), "expected `{expected}` in: {e}");
            assert!(e.contains("test.toml"), "{e}");
        }
        // Several problems are all reported.
        let e = err("[channel]\nlength = -1.0\nwidth = 0.0\n[foam]\nbubbles = 0\n");
        for key in ["channel.length", "channel.width", "foam.bubbles"] {
            assert!(e.contains(key), "{e}");
        }
    }

    #[test]
    fn bad_obstacle_and_run_values_are_named_with_their_key_path() {
        let obstacle = |body: &str| format!("{MINIMAL}[obstacle]\n{body}\n");
        let circle = "shape = { kind = \"circle\" }";
        let cases: Vec<(String, &str)> = vec![
            (obstacle(&format!("{circle}\narea_ratio = 0")), "obstacle.area_ratio = 0:"),
            (obstacle(&format!("{circle}\narea_ratio = nan")), "obstacle.area_ratio = NaN:"),
            // 200 bubble areas: a circle of diameter 0.71 in a channel 0.8 wide, 1 long but 30
            // bubbles, so A_b = 0.0267 and the circle is far too big.
            (obstacle(&format!("{circle}\narea_ratio = 20")), "obstacle.area_ratio = 20: the obstacle (x from"),
            (obstacle(&format!("{circle}\narea_ratio = 1\ncentre = [0.5, 0.05]")), "move obstacle.centre"),
            (obstacle(&format!("{circle}\narea_ratio = 1\ncentre = [0.01, 0.4]")), "obstacle.area_ratio = 1:"),
            (obstacle(&format!("{circle}\narea_ratio = 1\ncentre = [inf, 0.4]")), "obstacle.centre = [inf, 0.4]:"),
            (
                obstacle(&format!("{circle}\narea_ratio = 1\nincidence_degrees = nan")),
                "obstacle.incidence_degrees = NaN:",
            ),
            (obstacle(&format!("{circle}\narea_ratio = 1\ngrowth_steps = 0")), "obstacle.growth_steps = 0:"),
            (
                obstacle(&format!("{circle}\narea_ratio = 1\ngrowth_steps = 1000000000")),
                "obstacle.growth_steps = 1000000000: at most 1000 growth steps",
            ),
            (
                obstacle("shape = { kind = \"rounded_square\", corner_fraction = 0.5 }\narea_ratio = 1"),
                "obstacle.shape.corner_fraction = 0.5:",
            ),
            (
                obstacle("shape = { kind = \"diamond\", corner_fraction = 0 }\narea_ratio = 1"),
                "obstacle.shape.corner_fraction = 0:",
            ),
            (
                obstacle("shape = { kind = \"symmetric_aerofoil\", r1 = -1, r2 = 1, l = 3 }\narea_ratio = 1"),
                "obstacle.shape.r1 = -1:",
            ),
            (
                obstacle("shape = { kind = \"symmetric_aerofoil\", r1 = 2, r2 = 0.5, l = 1 }\narea_ratio = 1"),
                "obstacle.shape.l = 1: must exceed |r1 - r2| = 1.5",
            ),
            (
                obstacle(
                    "shape = { kind = \"asymmetric_aerofoil\", r1 = 3, r2 = 0.75, theta1_degrees = 180 }\narea_ratio = 1",
                ),
                "obstacle.shape.theta1_degrees = 180:",
            ),
            (
                obstacle(
                    "shape = { kind = \"asymmetric_aerofoil\", r1 = 3, r2 = 0, theta1_degrees = 30 }\narea_ratio = 1",
                ),
                "obstacle.shape.r2 = 0:",
            ),
            (
                obstacle(
                    "shape = { kind = \"flat_bottomed_aerofoil\", leading = 0.41, trailing = 0.17, upper = 0.3, height = 1.59 }\n\
                     area_ratio = 1",
                ),
                // The shape as written (keys after `kind` in the TOML library's order), then why.
                "obstacle.shape = { kind = \"flat_bottomed_aerofoil\", ",
            ),
            (
                obstacle(
                    "shape = { kind = \"flat_bottomed_aerofoil\", leading = 0.41, trailing = -0.17, upper = 3, height = 1 }\n\
                     area_ratio = 1",
                ),
                "obstacle.shape.trailing = -0.17:",
            ),
            (
                obstacle(
                    "shape = { kind = \"flat_bottomed_aerofoil\", leading = 0.41, trailing = 0.17, upper = 0.3, height = 1.59 }\n\
                     area_ratio = 1",
                ),
                "}: cannot build the outline: impossible shape: the upper radius must exceed both edge radii",
            ),
            (
                obstacle(
                    "shape = { kind = \"rounded_polygon\", corners = [[0, 0], [1, 0]], radius = 0.1 }\narea_ratio = 1",
                ),
                "obstacle.shape.corners = [[0.0, 0.0], [1.0, 0.0]]: need at least 3 corners",
            ),
            (
                obstacle(
                    "shape = { kind = \"rounded_polygon\", corners = [[0, 0], [1, 0], [0, 1]], radius = 0 }\narea_ratio = 1",
                ),
                "obstacle.shape.radius = 0:",
            ),
            (
                // Clockwise corners.
                obstacle(
                    "shape = { kind = \"rounded_polygon\", corners = [[0, 0], [0, 1], [1, 0]], radius = 0.1 }\narea_ratio = 1",
                ),
                "cannot build the outline: impossible shape: corner 0 is not convex",
            ),
            (obstacle("shape = { kind = \"ellipse\", aspect = 0.5 }\narea_ratio = 1"), "obstacle.shape.aspect = 0.5:"),
            (
                obstacle("shape = { kind = \"ellipse\", aspect = 2, tolerance = 0 }\narea_ratio = 1"),
                "obstacle.shape.tolerance = 0:",
            ),
            (format!("{MINIMAL}[run]\niterations = 0\n"), "run.iterations = 0:"),
            (
                format!("{MINIMAL}[run]\niterations = 10\ntransient = 10\n"),
                "run.transient = 10: must be below run.iterations = 10",
            ),
            (format!("{MINIMAL}[run]\niterations = 100\n"), "run.transient = 600:"),
            (format!("{MINIMAL}[run]\narea_step = 0\n"), "run.area_step = 0:"),
            (format!("{MINIMAL}[run]\narea_step = -5e-4\n"), "run.area_step = -0.0005:"),
        ];
        for (text, expected) in cases {
            let e = err(&text);
            assert!(e.contains(expected), "expected `{expected}` in: {e}");
            assert!(e.contains("test.toml"), "{e}");
        }
        // A bad channel is reported, and the obstacle is not built on it.
        let e = err(
            "[channel]\nlength = -1.0\nwidth = 0.8\n[foam]\nbubbles = 30\n[obstacle]\nshape = { kind = \"circle\" }\narea_ratio = 1\n",
        );
        assert!(e.contains("channel.length = -1:") && !e.contains("obstacle"), "{e}");
        // The margin is one T1 length: a circle touching the wall zone fails with the default
        // t1_length and fits with t1_length = 0.
        let near = "[obstacle]\nshape = { kind = \"circle\" }\narea_ratio = 1\ncentre = [0.5, 0.0927]\n";
        // Radius sqrt(0.8 / 30 / pi) = 0.09213: the bottom is at 0.00057, inside 1e-3 of the wall.
        assert!(err(&format!("{MINIMAL}{near}")).contains("topology.t1_length = 0.001"));
        assert!(parse(&format!("{MINIMAL}{near}[topology]\nt1_length = 0\n")).is_ok());
    }
}
