//! What the rest of foamflow takes from a scene: the domain, the foam generator's spec, the
//! solver options, the obstacle and the run (angles in radians, defaults filled in).

use super::{Areas, Obstacle, ObstacleShape, OutlinePiece, Recording, Run, Scene, YBoundaryKind};
use crate::flow::{FlowSpec, ObstacleSpec};
use crate::generate::{AreaDistribution, FoamSpec};
use crate::geometry::Vec2;
use crate::geometry::domain::{Domain, YBoundary};
use crate::geometry::outline::{Piece, Shape};
use crate::solver::SolverOptions;

impl OutlinePiece {
    fn to_piece(&self) -> Piece {
        match *self {
            OutlinePiece::Segment { from, to } => {
                Piece::Segment { from: Vec2::new(from[0], from[1]), to: Vec2::new(to[0], to[1]) }
            }
            OutlinePiece::Arc { centre, radius, start_degrees, sweep_degrees } => Piece::Arc {
                centre: Vec2::new(centre[0], centre[1]),
                radius,
                start_angle: start_degrees.to_radians(),
                sweep: sweep_degrees.to_radians(),
            },
        }
    }
}

impl ObstacleShape {
    /// The outline shape of the geometry module (angles in radians there).
    pub fn to_shape(&self) -> Shape {
        match *self {
            ObstacleShape::Circle {} => Shape::Circle,
            ObstacleShape::HorizontalStadium {} => Shape::HorizontalStadium,
            ObstacleShape::VerticalStadium {} => Shape::VerticalStadium,
            ObstacleShape::RoundedSquare { corner_fraction } => Shape::RoundedSquare { corner_fraction },
            ObstacleShape::Diamond { corner_fraction } => Shape::Diamond { corner_fraction },
            ObstacleShape::DiamondCircle { corner_fraction } => Shape::DiamondCircle { corner_fraction },
            ObstacleShape::SymmetricAerofoil { r1, r2, l } => Shape::SymmetricAerofoil { r1, r2, l },
            ObstacleShape::AsymmetricAerofoil { r1, r2, theta1_degrees } => {
                Shape::AsymmetricAerofoil { r1, r2, theta1: theta1_degrees.to_radians() }
            }
            ObstacleShape::FlatBottomedAerofoil { leading, trailing, upper, height } => {
                Shape::FlatBottomedAerofoil { leading, trailing, upper, height }
            }
            ObstacleShape::RoundedPolygon { ref corners, radius } => {
                Shape::RoundedPolygon { corners: corners.iter().map(|&[x, y]| Vec2::new(x, y)).collect(), radius }
            }
            ObstacleShape::Ellipse { aspect, tolerance } => Shape::Ellipse { aspect, tolerance },
            ObstacleShape::Custom { ref pieces } => {
                Shape::Custom { pieces: pieces.iter().map(OutlinePiece::to_piece).collect() }
            }
        }
    }
}

impl Scene {
    /// The simulation domain of the channel.
    pub fn domain(&self) -> Domain {
        let y = match self.channel.y_boundary {
            YBoundaryKind::Walls => YBoundary::Walls { width: self.channel.width },
            YBoundaryKind::Periodic => YBoundary::Periodic { ly: self.channel.width },
        };
        Domain { lx: self.channel.length, y }
    }

    /// What the foam generator needs to build the initial foam.
    pub fn foam_spec(&self) -> FoamSpec {
        let areas = match self.foam.areas {
            Areas::Monodisperse {} => AreaDistribution::Monodisperse,
            Areas::Polydisperse { spread } => AreaDistribution::Polydisperse { spread },
            Areas::Bidisperse { ratio, large_fraction } => AreaDistribution::Bidisperse { ratio, large_fraction },
        };
        FoamSpec {
            domain: self.domain(),
            bubbles: self.foam.bubbles,
            seed: self.foam.seed,
            lloyd_steps: self.foam.lloyd_steps,
            areas,
            gamma: self.foam.gamma,
        }
    }

    /// Solver options: the `[solver]` and `[topology]` keys, defaults for what is absent.
    pub fn solver_options(&self) -> SolverOptions {
        let solver = self.solver.clone().unwrap_or_default();
        let topology = self.topology.clone().unwrap_or_default();
        SolverOptions {
            force_tolerance: solver.force_tolerance,
            area_tolerance: solver.area_tolerance,
            max_newton_steps: solver.max_newton_steps,
            t1_length: topology.t1_length,
            push: None,
        }
    }

    /// Mean bubble area `A_b`: the channel's area over the number of bubbles (the unit of
    /// `obstacle.area_ratio`).
    pub fn mean_bubble_area(&self) -> f64 {
        self.channel.length * self.channel.width / self.foam.bubbles as f64
    }

    /// The `[recording]` keys, defaults for what is absent.
    pub fn recording_settings(&self) -> Recording {
        self.recording.clone().unwrap_or_default()
    }

    /// The `[run]` keys, defaults for what is absent.
    pub fn run_settings(&self) -> Run {
        self.run.clone().unwrap_or_default()
    }

    /// The obstacle of `[obstacle]` with its defaults filled in and angles in radians.
    pub(super) fn obstacle_spec(&self, obstacle: &Obstacle) -> ObstacleSpec {
        let [x, y] = obstacle.centre.unwrap_or([0.5 * self.channel.length, 0.5 * self.channel.width]);
        ObstacleSpec {
            shape: obstacle.shape.to_shape(),
            area_ratio: obstacle.area_ratio,
            centre: Vec2::new(x, y),
            incidence: obstacle.incidence_degrees.to_radians(),
            growth_steps: obstacle.growth_steps,
        }
    }

    /// Everything `foamflow run` needs: the foam, the solver options, the obstacle (if any) and
    /// the run's length and push.
    pub fn flow_spec(&self) -> FlowSpec {
        let run = self.run_settings();
        FlowSpec {
            foam: self.foam_spec(),
            solver: self.solver_options(),
            obstacle: self.obstacle.as_ref().map(|o| self.obstacle_spec(o)),
            area_step: run.area_step,
            iterations: run.iterations,
            transient: run.transient,
            checkpoint_every: self.recording_settings().checkpoint_every,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{MINIMAL, parse};
    use super::*;
    use crate::geometry::outline;
    use std::path::Path;

    #[test]
    fn every_key_reaches_the_options_and_spec() {
        let s = parse(
            "[channel]\nlength = 2.0\nwidth = 0.5\ny_boundary = \"periodic\"\n\
             [foam]\nbubbles = 40\nseed = 7\nlloyd_steps = 5\ngamma = 2.5\n\
             areas = { kind = \"bidisperse\", ratio = 100, large_fraction = 0.1 }\n\
             [solver]\nforce_tolerance = 1e-8\narea_tolerance = 1e-11\nmax_newton_steps = 50\n\
             [topology]\nt1_length = 0.0\n",
        )
        .unwrap();
        let spec = s.foam_spec();
        assert_eq!(spec.domain, Domain { lx: 2.0, y: YBoundary::Periodic { ly: 0.5 } });
        assert_eq!((spec.bubbles, spec.seed, spec.lloyd_steps, spec.gamma), (40, 7, 5, 2.5));
        assert!(matches!(
            spec.areas,
            AreaDistribution::Bidisperse { ratio, large_fraction } if ratio == 100.0 && large_fraction == 0.1
        ));
        let o = s.solver_options();
        assert_eq!((o.force_tolerance, o.area_tolerance, o.max_newton_steps, o.t1_length), (1e-8, 1e-11, 50, 0.0));

        let s = parse(&format!("{MINIMAL}areas = {{ kind = \"polydisperse\", spread = 0.3 }}\n")).unwrap();
        assert!(matches!(s.foam_spec().areas, AreaDistribution::Polydisperse { spread } if spread == 0.3));
    }

    #[test]
    fn obstacle_and_run_defaults() {
        let s = parse(MINIMAL).unwrap();
        let f = s.flow_spec();
        assert!(f.obstacle.is_none());
        assert_eq!((f.iterations, f.transient, f.area_step), (1500, 600, 5e-4));
        let s =
            parse(&format!("{MINIMAL}[obstacle]\nshape = {{ kind = \"circle\" }}\narea_ratio = 2\n[run]\n")).unwrap();
        let o = s.flow_spec().obstacle.unwrap();
        // The centre of the channel, no incidence, 10 growth steps.
        assert_eq!((o.area_ratio, o.centre, o.incidence, o.growth_steps), (2.0, Vec2::new(0.5, 0.4), 0.0, 10));
        assert_eq!(s.run_settings(), Run::default());
        for (shape, expected) in [
            ("{ kind = \"rounded_square\" }", Shape::square()),
            ("{ kind = \"diamond\" }", Shape::diamond()),
            ("{ kind = \"ellipse\", aspect = 2 }", Shape::Ellipse { aspect: 2.0, tolerance: 1e-4 }),
        ] {
            let s = parse(&format!("{MINIMAL}[obstacle]\nshape = {shape}\narea_ratio = 2\n")).unwrap();
            assert_eq!(s.flow_spec().obstacle.unwrap().shape, expected, "{shape}");
        }
    }

    #[test]
    fn every_obstacle_and_run_key_reaches_the_flow_spec() {
        let s = parse(&format!(
            "{MINIMAL}[obstacle]\nshape = {{ kind = \"asymmetric_aerofoil\", r1 = 3, r2 = 0.75, theta1_degrees = 30 }}\n\
             area_ratio = 2\ncentre = [0.45, 0.3]\nincidence_degrees = -90\ngrowth_steps = 3\n\
             [run]\niterations = 40\ntransient = 39\narea_step = 1e-3\n"
        ))
        .unwrap();
        let f = s.flow_spec();
        assert_eq!((f.iterations, f.transient, f.area_step), (40, 39, 1e-3));
        let o = f.obstacle.unwrap();
        assert_eq!(o.shape, Shape::AsymmetricAerofoil { r1: 3.0, r2: 0.75, theta1: 30f64.to_radians() });
        assert_eq!((o.area_ratio, o.centre, o.growth_steps), (2.0, Vec2::new(0.45, 0.3), 3));
        assert!((o.incidence + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        // The foam and solver keys reach the flow spec as they reach foam_spec and solver_options.
        assert_eq!(f.foam.bubbles, 30);
        assert_eq!(f.solver.max_newton_steps, s.solver_options().max_newton_steps);

        for (shape, expected) in [
            ("{ kind = \"circle\" }", Shape::Circle),
            ("{ kind = \"horizontal_stadium\" }", Shape::HorizontalStadium),
            ("{ kind = \"vertical_stadium\" }", Shape::VerticalStadium),
            ("{ kind = \"rounded_square\", corner_fraction = 0.25 }", Shape::RoundedSquare { corner_fraction: 0.25 }),
            ("{ kind = \"diamond\", corner_fraction = 0.2 }", Shape::Diamond { corner_fraction: 0.2 }),
            ("{ kind = \"diamond_circle\" }", Shape::DiamondCircle { corner_fraction: 0.125 }),
            (
                "{ kind = \"symmetric_aerofoil\", r1 = 1, r2 = 0.5, l = 3.4 }",
                Shape::SymmetricAerofoil { r1: 1.0, r2: 0.5, l: 3.4 },
            ),
            (
                "{ kind = \"flat_bottomed_aerofoil\", leading = 0.41, trailing = 0.17, upper = 3.46, height = 1.59 }",
                Shape::flat_bottomed_figure_7b(),
            ),
            (
                "{ kind = \"rounded_polygon\", corners = [[0, 0], [2, 0], [1, 1.5]], radius = 0.1 }",
                Shape::RoundedPolygon {
                    corners: vec![Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0), Vec2::new(1.0, 1.5)],
                    radius: 0.1,
                },
            ),
            ("{ kind = \"ellipse\", aspect = 3, tolerance = 1e-3 }", Shape::Ellipse { aspect: 3.0, tolerance: 1e-3 }),
        ] {
            let s = parse(&format!("{MINIMAL}[obstacle]\nshape = {shape}\narea_ratio = 2\n")).unwrap();
            assert_eq!(s.flow_spec().obstacle.unwrap().shape, expected, "{shape}");
            assert_eq!(s.obstacle.as_ref().unwrap().shape.to_shape(), expected);
        }
    }

    /// The cross-sections quoted in the scenes' comments, in units of the bubble diameter
    /// `d_b = sqrt(4 A_b / pi)`.
    #[test]
    fn the_scenes_cross_sections_are_as_their_comments_say() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        let height = |name: &str| {
            let s = Scene::load(dir.join(name)).unwrap();
            let o = s.flow_spec().obstacle.unwrap();
            let outline = outline::build(&o.shape, o.area_ratio * s.mean_bubble_area(), o.centre, o.incidence).unwrap();
            let (lo, hi) = outline.bounds();
            (hi.y - lo.y) / (4.0 * s.mean_bubble_area() / std::f64::consts::PI).sqrt()
        };
        for (name, expected) in [
            ("circle.toml", 10f64.sqrt()),
            ("horizontal-stadium.toml", 2.10),
            ("vertical-stadium.toml", 4.19),
            ("rounded-square.toml", 2.82),
            ("diamond.toml", 3.70),
            ("diamond-circle-tip-downstream.toml", 3.07),
            ("diamond-circle-tip-upstream.toml", 3.07),
            ("ellipse-45.toml", 4.61),
            ("symmetric-aerofoil.toml", 2.10),
            ("asymmetric-aerofoil.toml", 2.00),
            ("flat-bottomed-aerofoil.toml", 1.68),
        ] {
            let h = height(name);
            assert!((h - expected).abs() < 0.006, "{name}: H/d_b = {h}, the comment says {expected}");
        }
    }
}
