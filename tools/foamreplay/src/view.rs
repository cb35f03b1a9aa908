//! `foamreplay view`: a recording into the rerun viewer, on an `iteration` timeline.
//!
//! Entities (all under one 3D view looking straight down on the plane z = 0, y up):
//! - `foam/walls`, `foam/obstacle`, `foam/obstacle_fill`, `foam/push_line`, `foam/flow` (an
//!   arrow along the flow): static geometry.
//! - `foam/films`: every film of a frame as one batch of line strips (arcs sampled as curves).
//! - `foam/bubbles`: every bubble of a frame as one triangle mesh, coloured by its pressure,
//!   side number or area (`--colour-by`, [`crate::colouring`]); `foam/colour_bar` is its scale.
//! - `foam/forces`: the network, pressure and total force on the obstacle, as arrows.
//! - `foam/events`: the topological changes of each iteration, as markers.
//! - `foam/bubble_info`: a point per bubble centroid whose label (shown on hover) gives its id,
//!   pressure, area and sides.
//! - `foam/layers/...`: the field layers asked for (`--layers`, [`crate::layers`]).
//! - `plots/...`: time series, sent as columns.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use rerun::external::re_log_types::{BlueprintActivationCommand, LogMsg, RecordingId};
use rerun::external::re_sdk_types::blueprint::{archetypes as bpa, components as bpc};
use rerun::{AsComponents, RecordingStream, RecordingStreamBuilder, TimeColumn};

use crate::colormap::diverging;
use crate::colouring::{ColourBy, Colouring};
use crate::geometry::{ArcSampling, Cell, Outline, P, area_centroid};
use crate::layers::{FrameLayers, Layer, Rest};
use crate::series::{self, McapFile, ReadStatus, Series};
use foamproto::v1::{EventKind, Frame, RunInfo};

pub const TIMELINE: &str = "iteration";

/// How long `view` waits for a viewer to take the data before giving up, unless the environment
/// variable `FOAMREPLAY_VIEWER_TIMEOUT` (seconds) says otherwise.
pub const VIEWER_TIMEOUT_SECONDS: u64 = 60;

fn viewer_timeout() -> u64 {
    std::env::var("FOAMREPLAY_VIEWER_TIMEOUT").ok().and_then(|v| v.parse().ok()).unwrap_or(VIEWER_TIMEOUT_SECONDS)
}

/// Where the replay goes.
pub enum Target {
    /// Start a viewer (the `rerun` executable on the PATH) listening on `port` and stream to it;
    /// a viewer already listening there is streamed to instead.
    Spawn { port: u16 },
    /// Stream to a running viewer at this gRPC URL.
    Connect(String),
    /// Write an .rrd file.
    Save(PathBuf),
}

pub struct Options {
    pub target: Target,
    /// Log every n-th frame only (1: all).
    pub frame_step: usize,
    /// Leave out everything after this iteration, so that the viewer opens there (a blueprint
    /// cannot set rerun's time cursor).
    pub until: Option<u32>,
    /// Send only the last frame (up to `until`): for a screenshot.
    pub last_frame_only: bool,
    pub colour_by: ColourBy,
    /// The field layers to draw over the foam.
    pub layers: Vec<Layer>,
}

/// What was sent.
#[derive(Debug, serde::Serialize)]
pub struct Sent {
    pub frames: usize,
    /// Iteration of the last frame sent.
    pub last_frame: Option<u32>,
    pub forces: usize,
    pub solver: usize,
    pub events: usize,
    /// The bubbles' colour scale.
    pub colouring: Colouring,
    pub series_status: ReadStatus,
    pub frames_status: ReadStatus,
}

fn p3(p: P, z: f32) -> [f32; 3] {
    [p[0] as f32, p[1] as f32, z]
}

/// Rows of one entity at one iteration, as a column chunk (no other timeline is attached).
pub(crate) fn send_row(rec: &RecordingStream, path: &str, iteration: i64, arch: &dyn AsComponents) -> Result<()> {
    let columns = arch
        .as_serialized_batches()
        .into_iter()
        .map(|b| {
            let n = rerun::external::arrow::array::Array::len(&b.array);
            b.partitioned([n])
        })
        .collect::<Result<Vec<_>, _>>()?;
    rec.send_columns(path, [TimeColumn::new_sequence(TIMELINE, [iteration])], columns)?;
    Ok(())
}

/// Geometry of one frame, ready to log.
pub struct FrameGeometry {
    pub films: Vec<Vec<[f32; 3]>>,
    pub mesh_positions: Vec<[f32; 3]>,
    pub mesh_colors: Vec<rerun::Color>,
    pub mesh_triangles: Vec<[u32; 3]>,
}

pub fn frame_geometry(cell: &Cell, periodic_y: bool, frame: &Frame, colouring: &Colouring) -> Result<FrameGeometry> {
    let network = frame.network.as_ref().context("the frame has no network")?;
    let films = cell.films(network)?;
    let mut clipped = Vec::new();
    for f in &films {
        cell.clip_polyline_to_cell(f, periodic_y, &mut clipped);
    }
    let films = clipped.iter().map(|f| f.iter().map(|&p| p3(p, 0.002)).collect()).collect();

    let bubbles = cell.bubbles(network, ArcSampling::Drawing)?;
    // A bubble without its value (a frame lacking the quantity) is drawn in the centre colour.
    let values = colouring.by.values(frame);
    let (mut positions, mut colors, mut triangles) = (Vec::new(), Vec::new(), Vec::new());
    let mut pieces = Vec::new();
    for (b, poly) in bubbles.iter().enumerate() {
        if poly.len() < 3 {
            continue;
        }
        let [r, g, bl] = colouring.colour(values.get(b).copied().unwrap_or(colouring.centre));
        let color = rerun::Color::from_rgb(r, g, bl);
        pieces.clear();
        cell.clip_polygon_to_cell(poly, periodic_y, &mut pieces);
        for piece in &pieces {
            // A fan from the centroid: right for star-shaped bubbles, which foam bubbles are.
            let (area, c) = area_centroid(piece);
            if area.abs() < 1e-18 {
                continue;
            }
            let base = positions.len() as u32;
            positions.push(p3(c, 0.0));
            positions.extend(piece.iter().map(|&q| p3(q, 0.0)));
            colors.extend(std::iter::repeat_n(color, piece.len() + 1));
            let n = piece.len() as u32;
            for i in 0..n {
                triangles.push([base, base + 1 + i, base + 1 + (i + 1) % n]);
            }
        }
    }
    Ok(FrameGeometry { films, mesh_positions: positions, mesh_colors: colors, mesh_triangles: triangles })
}

/// Each bubble's centroid and its hover text: id, pressure (minus the mean), area, sides.
pub fn bubble_points(frame: &Frame) -> (Vec<[f32; 3]>, Vec<String>) {
    let (Some(n), Some(b)) = (&frame.network, &frame.bubbles) else { return (vec![], vec![]) };
    let count = b.centroid_x.len().min(b.centroid_y.len());
    let mean = if b.pressure.is_empty() { 0.0 } else { b.pressure.iter().sum::<f64>() / b.pressure.len() as f64 };
    let mut positions = Vec::with_capacity(count);
    let mut labels = Vec::with_capacity(count);
    for k in 0..count {
        positions.push(p3([b.centroid_x[k], b.centroid_y[k]], 0.007));
        let id = n.bubble_id.get(k).map_or("?".to_string(), |i| i.to_string());
        let p = b.pressure.get(k).map_or("-".to_string(), |p| crate::number::plain(p - mean, 4));
        let a = b.area.get(k).map_or("-".to_string(), |a| crate::number::plain(*a, 4));
        let sides = b.sides.get(k).map_or("-".to_string(), |s| s.to_string());
        labels.push(format!("bubble {id}: p - <p> = {p} gamma/L, area {a} L^2, {sides} sides"));
    }
    (positions, labels)
}

pub fn cell_of(run: &RunInfo) -> Result<(Cell, bool)> {
    let domain = run.domain.context("the /run message has no domain")?;
    if !(domain.length.is_finite() && domain.length > 0.0 && domain.width.is_finite() && domain.width > 0.0) {
        bail!("the /run message's domain is not usable (length {}, width {})", domain.length, domain.width);
    }
    let outline = run.obstacle.as_ref().and_then(Outline::new);
    Ok((Cell { length: domain.length, period_y: domain.width, outline }, domain.periodic_y))
}

pub fn view(file: &McapFile, options: &Options) -> Result<Sent> {
    // Pass 1: everything but the frames, the coloured quantity of every 10th frame for the
    // colour scale, and the first frame's rest texture for the layers' sizes.
    let mut samples = Vec::new();
    let mut first_frame = None;
    let mut series = Series::read_with(file, |index, data| {
        if index.is_multiple_of(10) {
            let frame: Frame = series::decode(data, "Frame")?;
            samples.extend(options.colour_by.values(&frame));
            if index == 0 {
                first_frame = Some(frame);
            }
        }
        Ok(())
    })?;
    let colouring = Colouring::of_samples(options.colour_by, &samples);
    let run = series.run().clone();
    let (cell, periodic_y) = cell_of(&run)?;
    let mut layers = if options.layers.iter().any(|l| *l != Layer::T1) {
        let Some(first) = &first_frame else {
            bail!("{}: no frame could be read, so no --layers", file.path.display());
        };
        let rest = Rest::of(first, &cell, periodic_y)?;
        Some(FrameLayers::new(&options.layers, &cell, periodic_y, &run, rest)?)
    } else {
        None
    };

    let builder = RecordingStreamBuilder::new("foamreplay").recording_name(format!(
        "{} ({})",
        run.scene_name,
        file.path.display()
    ));
    let rec = match &options.target {
        Target::Save(path) => builder.save(path).with_context(|| format!("cannot write {}", path.display()))?,
        Target::Spawn { port } => builder
            .spawn_opts(&rerun::SpawnOptions { port: *port, ..Default::default() })
            .context("cannot start the rerun viewer (is `rerun` on the PATH? pip install rerun-sdk==0.36.3)")?,
        Target::Connect(url) => {
            builder.connect_grpc_opts(url.clone()).with_context(|| format!("cannot connect to a viewer at {url}"))?
        }
    };
    if let Some(n) = options.until {
        series.forces.retain(|m| m.iteration <= n);
        series.solver.retain(|m| m.iteration <= n);
        series.events.retain(|m| m.iteration <= n);
    }
    send_blueprint(&rec, &run)?;
    log_static(&rec, &run, &cell, periodic_y)?;
    log_colour_bar(&rec, &cell, &colouring)?;
    log_series(&rec, &series, &run)?;
    if options.layers.contains(&Layer::T1) {
        crate::layers::send_t1(&rec, &series)?;
    }

    // Pass 2: the frames, one at a time (for `last_frame_only`, the last one up to `until`).
    let mut frames = 0usize;
    let mut index = 0usize;
    let mut last_frame = None;
    let step = options.frame_step.max(1);
    // `before`: the frame before this one when it was not sent (a shot), for the velocity layer.
    let mut send = |frame: &Frame, before: Option<&Frame>| -> Result<()> {
        let g = frame_geometry(&cell, periodic_y, frame, &colouring)
            .with_context(|| format!("frame of iteration {}", frame.iteration))?;
        let it = frame.iteration as i64;
        // Bubbles first: a viewer that is still loading shows films over their own bubbles.
        send_row(
            &rec,
            "foam/bubbles",
            it,
            &rerun::Mesh3D::new(g.mesh_positions)
                .with_vertex_colors(g.mesh_colors)
                .with_triangle_indices(g.mesh_triangles),
        )?;
        send_row(
            &rec,
            "foam/films",
            it,
            &rerun::LineStrips3D::new(g.films)
                .with_colors([rerun::Color::from_rgb(20, 20, 20)])
                .with_radii([rerun::Radius::new_ui_points(0.75)]),
        )?;
        // One point per bubble at its centroid, labelled for hovering (labels hidden): the mesh
        // stays one batch.
        let (positions, labels) = bubble_points(frame);
        send_row(
            &rec,
            "foam/bubble_info",
            it,
            &rerun::Points3D::new(positions)
                .with_labels(labels)
                .with_show_labels(false)
                .with_radii([rerun::Radius::new_ui_points(1.5)])
                .with_colors([rerun::Color::from_unmultiplied_rgba(40, 40, 40, 70)]),
        )?;
        if let Some(l) = &mut layers {
            if let Some(b) = before {
                l.remember(b).with_context(|| format!("frame of iteration {}", b.iteration))?;
            }
            l.send(&rec, frame).with_context(|| format!("frame of iteration {}", frame.iteration))?;
        }
        Ok(())
    };
    // For `last_frame_only`: the last frame, and the one before it (the velocity layer's).
    let (mut held, mut before_held): (Option<Frame>, Option<Frame>) = (None, None);
    let frames_status = series::for_each_frame(file, |frame| {
        if options.until.is_some_and(|n| frame.iteration > n) {
            return Ok(());
        }
        index += 1;
        if options.last_frame_only {
            before_held = held.replace(frame);
            return Ok(());
        }
        if !(index - 1).is_multiple_of(step) {
            return Ok(());
        }
        send(&frame, None)?;
        last_frame = Some(frame.iteration);
        frames += 1;
        Ok(())
    })?;
    if let Some(frame) = held {
        send(&frame, before_held.as_ref())?;
        last_frame = Some(frame.iteration);
        frames += 1;
    }
    match &options.target {
        Target::Save(path) => {
            rec.flush_blocking().with_context(|| format!("cannot finish writing {}", path.display()))?;
            drop(rec);
            if !path.exists() {
                bail!("{} was not written", path.display());
            }
        }
        Target::Spawn { .. } | Target::Connect(_) => {
            let seconds = viewer_timeout();
            let limit = std::time::Duration::from_secs(seconds);
            if let Err(e) = rec.flush_with_timeout(limit) {
                // Dropping the stream would wait for the viewer again: leave it to the exit.
                std::mem::forget(rec);
                match &options.target {
                    Target::Connect(url) => {
                        bail!("the viewer at {url} did not take the data within {seconds} s ({e}); is it running?")
                    }
                    _ => bail!(
                        "the spawned viewer did not take the data within {seconds} s ({e}): it could not start, most likely \
                         (no display or GPU here?). Save the run and open it where there is a display, \
                         `foamreplay view {file} --save run.rrd` then `rerun run.rrd`, or take a headless screenshot: \
                         `rerun --headless run.rrd --window-size 1280x800 --screenshot-to shot.png`",
                        file = file.path.display()
                    ),
                }
            }
        }
    }
    Ok(Sent {
        frames,
        last_frame,
        forces: series.forces.len(),
        solver: series.solver.len(),
        events: series.events.len(),
        colouring,
        series_status: series.status,
        frames_status,
    })
}

/// The bubbles' colour scale beside the channel: a bar of the diverging colours from
/// centre - half to centre + half (where the colour saturates), its ends and centre labelled, and
/// the quantity with its unit above it.
fn log_colour_bar(rec: &RecordingStream, cell: &Cell, colouring: &Colouring) -> Result<()> {
    let (l, w) = (cell.length as f32, cell.period_y as f32);
    let (x0, x1) = (1.03 * l, 1.03 * l + 0.03 * w);
    let steps = 32;
    let (mut positions, mut colors, mut triangles) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..steps {
        let (y0, y1) = (w * k as f32 / steps as f32, w * (k + 1) as f32 / steps as f32);
        let v = colouring.half * (2.0 * (k as f64 + 0.5) / steps as f64 - 1.0);
        let [r, g, b] = diverging(v, colouring.half);
        let base = positions.len() as u32;
        positions.extend([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]]);
        colors.extend([rerun::Color::from_rgb(r, g, b); 4]);
        triangles.extend([[base, base + 1, base + 2], [base, base + 2, base + 3]]);
    }
    rec.log_static(
        "foam/colour_bar",
        &rerun::Mesh3D::new(positions).with_vertex_colors(colors).with_triangle_indices(triangles),
    )?;
    let [lo, centre, hi] = colouring.ticks().map(|v| match colouring.by {
        ColourBy::Sides => format!("{}", v.round()),
        _ => crate::number::plain(v, 3),
    });
    // A signed pressure's upper end with its sign.
    let hi = if colouring.by == ColourBy::Pressure { format!("+{hi}") } else { hi };
    rec.log_static(
        "foam/colour_bar/labels",
        &rerun::Points3D::new([[x1, 0.0, 0.0], [x1, 0.5 * w, 0.0], [x1, w, 0.0], [x0, 1.06 * w, 0.0]])
            .with_labels([lo, centre, hi, colouring.by.label().to_string()])
            .with_show_labels(true)
            .with_radii([rerun::Radius::new_ui_points(1.0)])
            .with_colors([rerun::Color::from_rgb(0, 0, 0)]),
    )?;
    Ok(())
}

fn log_static(rec: &RecordingStream, run: &RunInfo, cell: &Cell, periodic_y: bool) -> Result<()> {
    rec.log_static("foam", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    let (l, w) = (cell.length, cell.period_y);
    let black = rerun::Color::from_rgb(0, 0, 0);
    if periodic_y {
        let frame = vec![
            [0.0, 0.0, 0.0],
            [l as f32, 0.0, 0.0],
            [l as f32, w as f32, 0.0],
            [0.0, w as f32, 0.0],
            [0.0, 0.0, 0.0],
        ];
        rec.log_static(
            "foam/walls",
            &rerun::LineStrips3D::new([frame])
                .with_colors([rerun::Color::from_rgb(150, 150, 150)])
                .with_radii([rerun::Radius::new_ui_points(0.5)]),
        )?;
    } else {
        rec.log_static(
            "foam/walls",
            &rerun::LineStrips3D::new([
                vec![[0.0, 0.0, 0.003], [l as f32, 0.0, 0.003]],
                vec![[0.0, w as f32, 0.003], [l as f32, w as f32, 0.003]],
            ])
            .with_colors([black])
            .with_radii([rerun::Radius::new_ui_points(2.0)]),
        )?;
    }
    // The flow runs along +x: an arrow above the channel, labelled.
    let y = (w * 1.06) as f32;
    rec.log_static(
        "foam/flow",
        &rerun::Arrows3D::from_vectors([[0.2 * l as f32, 0.0, 0.0]])
            .with_origins([[0.4 * l as f32, y, 0.004]])
            .with_colors([rerun::Color::from_rgb(0, 110, 200)])
            .with_radii([rerun::Radius::new_ui_points(2.5)])
            .with_labels(["flow"]),
    )?;
    if let (Some(outline), Some(obstacle)) = (&cell.outline, &run.obstacle) {
        let pts = outline.closed_points();
        rec.log_static(
            "foam/obstacle",
            &rerun::LineStrips3D::new([pts.iter().map(|&p| p3(p, 0.003)).collect::<Vec<_>>()])
                .with_colors([black])
                .with_radii([rerun::Radius::new_ui_points(1.5)]),
        )?;
        let c = obstacle.centre.map(|c| [c.x, c.y]).unwrap_or_else(|| area_centroid(&pts).1);
        let mut positions = vec![p3(c, 0.001)];
        positions.extend(pts[..pts.len() - 1].iter().map(|&p| p3(p, 0.001)));
        let n = (pts.len() - 1) as u32;
        let tris: Vec<[u32; 3]> = (0..n).map(|i| [0, 1 + i, 1 + (i + 1) % n]).collect();
        rec.log_static(
            "foam/obstacle_fill",
            &rerun::Mesh3D::new(positions)
                .with_triangle_indices(tris)
                .with_albedo_factor(rerun::Color::from_rgb(120, 120, 120).0),
        )?;
        // The push line: the seam half a channel length from the obstacle's centre.
        let x = (c[0] - l / 2.0).rem_euclid(l) as f32;
        rec.log_static(
            "foam/push_line",
            &rerun::LineStrips3D::new([vec![[x, 0.0, 0.004], [x, w as f32, 0.004]]])
                .with_colors([rerun::Color::from_rgb(0, 150, 60)])
                .with_radii([rerun::Radius::new_ui_points(1.5)])
                .with_labels(["push line"]),
        )?;
    }
    Ok(())
}

/// A time series with its name (unit included) and its own colour.
fn scalar_column(
    rec: &RecordingStream,
    path: &str,
    (name, colour): (&str, [u8; 3]),
    its: &[i64],
    values: Vec<f64>,
) -> Result<()> {
    let [r, g, b] = colour;
    rec.log_static(path, &rerun::SeriesLines::new().with_names([name]).with_colors([rerun::Color::from_rgb(r, g, b)]))?;
    rec.send_columns(
        path,
        [TimeColumn::new_sequence(TIMELINE, its.to_vec())],
        rerun::Scalars::new(values).columns_of_unit_batches()?,
    )?;
    Ok(())
}

// The series' colours: distinct and named (the network part orange, the pressure part purple, as
// in the force arrows; totals white, rerun's plots having a dark background).
const WHITE: [u8; 3] = [235, 235, 235];
const GREY: [u8; 3] = [150, 150, 150];
const ORANGE: [u8; 3] = [230, 120, 0];
const LIGHT_ORANGE: [u8; 3] = [250, 185, 100];
const PURPLE: [u8; 3] = [120, 0, 200];
const LIGHT_PURPLE: [u8; 3] = [190, 140, 235];
const RED: [u8; 3] = [200, 0, 0];
const BLUE: [u8; 3] = [31, 119, 180];
const GREEN: [u8; 3] = [44, 160, 44];
const TEAL: [u8; 3] = [0, 150, 150];

fn log_series(rec: &RecordingStream, series: &Series, run: &RunInfo) -> Result<()> {
    let f = &series.forces;
    if !f.is_empty() {
        let its: Vec<i64> = f.iter().map(|m| m.iteration as i64).collect();
        let v = |g: &dyn Fn(&foamproto::v1::Forces) -> f64| f.iter().map(g).collect::<Vec<f64>>();
        let xy = |v: &Option<foamproto::v1::Vec2>| v.map(|v| (v.x, v.y)).unwrap_or_default();
        scalar_column(
            rec,
            "plots/forces/network_drag",
            ("network drag (gamma)", ORANGE),
            &its,
            v(&|m| xy(&m.network).0),
        )?;
        scalar_column(
            rec,
            "plots/forces/network_lift",
            ("network lift (gamma)", LIGHT_ORANGE),
            &its,
            v(&|m| xy(&m.network).1),
        )?;
        scalar_column(
            rec,
            "plots/forces/pressure_drag",
            ("pressure drag (gamma)", PURPLE),
            &its,
            v(&|m| xy(&m.pressure_exact).0),
        )?;
        scalar_column(
            rec,
            "plots/forces/pressure_lift",
            ("pressure lift (gamma)", LIGHT_PURPLE),
            &its,
            v(&|m| xy(&m.pressure_exact).1),
        )?;
        scalar_column(rec, "plots/forces/drag", ("drag (gamma)", WHITE), &its, v(&|m| m.drag))?;
        scalar_column(rec, "plots/forces/lift", ("lift (gamma)", GREY), &its, v(&|m| m.lift))?;
        // A torque below round-off of the forces times the obstacle's size (a circle's: 1e-17) is
        // drawn as 0, so that it does not look like a signal; the names say so.
        let size = run.obstacle.as_ref().map_or(1.0, |o| (o.area.max(0.0) / std::f64::consts::PI).sqrt());
        let force_scale = f.iter().map(|m| m.drag.hypot(m.lift)).filter(|x| x.is_finite()).fold(0.0, f64::max);
        let floor = 1e-12 * force_scale.max(1.0) * size.max(1e-300);
        let torque = |get: &dyn Fn(&foamproto::v1::Forces) -> f64| {
            f.iter().map(|m| if get(m).abs() < floor { 0.0 } else { get(m) }).collect::<Vec<f64>>()
        };
        for (path, name, colour, get) in [
            (
                "plots/torque/torque",
                "torque",
                WHITE,
                &(|m: &foamproto::v1::Forces| m.torque) as &dyn Fn(&foamproto::v1::Forces) -> f64,
            ),
            ("plots/torque/torque_network", "network torque", ORANGE, &|m: &foamproto::v1::Forces| m.torque_network),
            ("plots/torque/torque_pressure", "pressure torque", PURPLE, &|m: &foamproto::v1::Forces| m.torque_pressure),
        ] {
            let label = format!("{name} (gamma L; below {} drawn as 0)", crate::number::plain(floor, 2));
            scalar_column(rec, path, (&label, colour), &its, torque(get))?;
        }
        let with_residual: Vec<(i64, f64)> =
            f.iter().filter_map(|m| m.momentum_residual.map(|r| (m.iteration as i64, r))).collect();
        if !with_residual.is_empty() {
            let (its, values): (Vec<i64>, Vec<f64>) = with_residual.into_iter().unzip();
            scalar_column(rec, "plots/momentum/residual", ("momentum residual (gamma)", RED), &its, values)?;
        }

        // Force arrows from the obstacle's centre, scaled so that the largest is two obstacle radii.
        if let Some(obstacle) = &run.obstacle {
            let c = obstacle.centre.map(|c| [c.x as f32, c.y as f32, 0.005]).unwrap_or_default();
            let radius = (obstacle.area.max(0.0) / std::f64::consts::PI).sqrt();
            let largest = f
                .iter()
                .flat_map(|m| {
                    let (nx, ny) = xy(&m.network);
                    let (px, py) = xy(&m.pressure_exact);
                    [nx.hypot(ny), px.hypot(py), m.drag.hypot(m.lift)]
                })
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max);
            let k = if largest > 0.0 && radius > 0.0 { 2.0 * radius / largest } else { 1.0 };
            let mut vectors = Vec::with_capacity(3 * f.len());
            for m in f {
                let (nx, ny) = xy(&m.network);
                let (px, py) = xy(&m.pressure_exact);
                for (x, y) in [(nx, ny), (px, py), (m.drag, m.lift)] {
                    let (x, y) = if x.is_finite() && y.is_finite() { (x, y) } else { (0.0, 0.0) };
                    vectors.push([(k * x) as f32, (k * y) as f32, 0.0]);
                }
            }
            let n = f.len();
            let colors = [
                rerun::Color::from_rgb(230, 120, 0),
                rerun::Color::from_rgb(120, 0, 200),
                rerun::Color::from_rgb(0, 0, 0),
            ];
            rec.send_columns(
                "foam/forces",
                [TimeColumn::new_sequence(TIMELINE, its.clone())],
                rerun::Arrows3D::update_fields()
                    .with_vectors(vectors)
                    .with_origins(std::iter::repeat_n(c, 3 * n))
                    .with_colors((0..n).flat_map(|_| colors))
                    .with_radii(std::iter::repeat_n(rerun::Radius::new_ui_points(2.0), 3 * n))
                    .columns(std::iter::repeat_n(3usize, n))?,
            )?;
            // Labelled on the arrows themselves: the 3D view has no legend.
            rec.log_static(
                "foam/forces",
                &rerun::Arrows3D::update_fields()
                    .with_labels(["network force", "pressure force", "total force"])
                    .with_show_labels(true),
            )?;
        }
    }
    let s = &series.solver;
    if !s.is_empty() {
        let its: Vec<i64> = s.iter().map(|m| m.iteration as i64).collect();
        let v = |g: &dyn Fn(&foamproto::v1::SolverStats) -> f64| s.iter().map(g).collect::<Vec<f64>>();
        let log10 = |x: f64| if x > 0.0 && x.is_finite() { x.log10() } else { -20.0 };
        scalar_column(rec, "plots/solver/newton_steps", ("Newton steps", BLUE), &its, v(&|m| m.newton_steps as f64))?;
        scalar_column(rec, "plots/solver/t1", ("T1s", ORANGE), &its, v(&|m| m.t1 as f64))?;
        scalar_column(
            rec,
            "plots/solver/contact_changes",
            ("contact changes (feet on and off)", TEAL),
            &its,
            v(&|m| (m.foot_on + m.foot_off) as f64),
        )?;
        scalar_column(
            rec,
            "plots/residuals/force",
            ("log10 force residual (gamma)", BLUE),
            &its,
            v(&|m| log10(m.force_residual)),
        )?;
        scalar_column(
            rec,
            "plots/residuals/area",
            ("log10 area residual (L^2)", GREEN),
            &its,
            v(&|m| log10(m.area_residual)),
        )?;
        scalar_column(rec, "plots/energy/energy", ("energy (gamma L)", WHITE), &its, v(&|m| m.energy))?;
        scalar_column(
            rec,
            "plots/time/wall_seconds",
            ("wall time per iteration (s)", GREY),
            &its,
            v(&|m| m.wall_seconds),
        )?;

        // Markers of each iteration's topological changes (none: an empty row clears them).
        let by_iteration: std::collections::HashMap<u32, &foamproto::v1::TopologyEvents> =
            series.events.iter().map(|e| (e.iteration, e)).collect();
        let (mut positions, mut colors, mut lengths) = (Vec::new(), Vec::new(), Vec::new());
        for m in s {
            let events = by_iteration.get(&m.iteration).map(|e| e.events.as_slice()).unwrap_or(&[]);
            let mut n = 0;
            for e in events {
                let Some(p) = e.position else { continue };
                if !(p.x.is_finite() && p.y.is_finite()) {
                    continue;
                }
                positions.push([p.x as f32, p.y as f32, 0.006]);
                colors.push(match EventKind::try_from(e.kind) {
                    Ok(EventKind::T1) => rerun::Color::from_rgb(255, 140, 0),
                    Ok(EventKind::FootOn) | Ok(EventKind::FootOff) => rerun::Color::from_rgb(0, 170, 170),
                    Ok(EventKind::PinchOff) => rerun::Color::from_rgb(220, 0, 220),
                    _ => rerun::Color::from_rgb(128, 128, 128),
                });
                n += 1;
            }
            lengths.push(n);
        }
        let total = positions.len();
        rec.send_columns(
            "foam/events",
            [TimeColumn::new_sequence(TIMELINE, its)],
            rerun::Points3D::update_fields()
                .with_positions(positions)
                .with_colors(colors)
                .with_radii(std::iter::repeat_n(rerun::Radius::new_ui_points(5.0), total))
                .columns(lengths)?,
        )?;
    }
    Ok(())
}

/// Deterministic ids for the blueprint's containers and views.
fn uuid(n: u8) -> [u8; 16] {
    let mut b = *b"foamreplay-view-";
    b[15] = n;
    b[6] = (b[6] & 0x0f) | 0x40; // version 4 layout bits, so that viewers treat it as a UUID
    b[8] = (b[8] & 0x3f) | 0x80;
    b
}

fn uuid_string(b: [u8; 16]) -> String {
    let h: String = b.iter().map(|x| format!("{x:02x}")).collect();
    format!("{}-{}-{}-{}-{}", &h[0..8], &h[8..12], &h[12..16], &h[16..20], &h[20..32])
}

/// The layout: the foam (a 3D view looking straight down, white background, no grid) on the
/// left; the force plots, then torque / momentum / energy and the solver's plots on the right.
fn send_blueprint(rec: &RecordingStream, run: &RunInfo) -> Result<()> {
    let (bp, storage) =
        RecordingStreamBuilder::new("foamreplay").recording_id(RecordingId::random()).blueprint().memory()?;
    bp.set_time_sequence("blueprint", 0);
    let domain = run.domain.unwrap_or_default();
    let (l, w) = (domain.length as f32, domain.width as f32);

    let mut next = 0u8;
    let mut view = |class: &str, name: &str, origin: &str| -> Result<String> {
        next += 1;
        let path = format!("view/{}", uuid_string(uuid(next)));
        bp.log(format!("{path}/ViewContents"), &bpa::ViewContents::new([bpc::QueryExpression("$origin/**".into())]))?;
        bp.log(
            path.clone(),
            &bpa::ViewBlueprint::new(bpc::ViewClass(class.into())).with_display_name(name).with_space_origin(origin),
        )?;
        if class == "TimeSeries" {
            // Top left, over the start of the run (the obstacle's growth and the transient's
            // rise), where the curves are lowest: rerun's default corner covers the steady part.
            bp.log(format!("{path}/PlotLegend"), &bpa::PlotLegend::new().with_corner(bpc::Corner2D::LeftTop))?;
        }
        Ok(path)
    };
    let foam = view("3D", "foam", "/foam")?;
    let forces = view("TimeSeries", "forces", "/plots/forces")?;
    let torque = view("TimeSeries", "torque", "/plots/torque")?;
    let momentum = view("TimeSeries", "momentum residual", "/plots/momentum")?;
    let energy = view("TimeSeries", "energy", "/plots/energy")?;
    let solver = view("TimeSeries", "Newton steps, T1s", "/plots/solver")?;
    let residuals = view("TimeSeries", "residuals", "/plots/residuals")?;
    let time = view("TimeSeries", "wall time", "/plots/time")?;

    // Straight down on the cell's centre, from far enough to see it whole.
    let height = 0.9 * l.max(1.6 * w);
    bp.log(
        format!("{foam}/EyeControls3D"),
        &bpa::EyeControls3D::new()
            .with_position([l / 2.0, w / 2.0, height])
            .with_look_target([l / 2.0, w / 2.0, 0.0])
            .with_eye_up([0.0, 1.0, 0.0]),
    )?;
    bp.log(
        format!("{foam}/Background"),
        &bpa::Background::new(bpc::BackgroundKind::SolidColor).with_color(rerun::Color::from_rgb(255, 255, 255)),
    )?;
    bp.log(format!("{foam}/LineGrid3D"), &bpa::LineGrid3D::new().with_visible(false))?;

    let mut containers = 0u8;
    let mut container = |kind: bpc::ContainerKind, contents: &[&String], shares: Option<Vec<f32>>| -> Result<String> {
        containers += 1;
        let path = format!("container/{}", uuid_string(uuid(100 + containers)));
        let mut arch = bpa::ContainerBlueprint::new(kind)
            .with_contents(contents.iter().map(|c| bpc::IncludedContent(c.as_str().into())));
        if let Some(s) = shares {
            arch = match kind {
                bpc::ContainerKind::Horizontal => arch.with_col_shares(s),
                _ => arch.with_row_shares(s),
            };
        }
        bp.log(path.clone(), &arch)?;
        Ok(path)
    };
    let middle = container(bpc::ContainerKind::Tabs, &[&torque, &momentum, &energy], None)?;
    let bottom = container(bpc::ContainerKind::Tabs, &[&solver, &residuals, &time], None)?;
    let right = container(bpc::ContainerKind::Vertical, &[&forces, &middle, &bottom], Some(vec![2.0, 1.0, 1.0]))?;
    let root = container(bpc::ContainerKind::Horizontal, &[&foam, &right], Some(vec![3.0, 2.0]))?;
    let root_id = uuid(100 + containers);
    let _ = root;
    bp.log(
        "viewport",
        &bpa::ViewportBlueprint::new()
            .with_root_container(bpc::RootContainer(root_id.into()))
            .with_auto_layout(false)
            .with_auto_views(false),
    )?;
    bp.log("blueprint_panel", &bpa::PanelBlueprint::new().with_state(bpc::PanelState::Collapsed))?;
    bp.log("selection_panel", &bpa::PanelBlueprint::new().with_state(bpc::PanelState::Collapsed))?;
    // Open on the last iteration (following the data as it arrives), the timeline collapsed to its
    // bar.
    bp.log(
        "time_panel",
        &bpa::TimePanelBlueprint::new()
            .with_state(bpc::PanelState::Collapsed)
            .with_timeline(TIMELINE)
            .with_play_state(bpc::PlayState::Following),
    )?;
    bp.flush_blocking().ok();
    let msgs = storage.take();
    let blueprint_id = match msgs.first() {
        Some(LogMsg::SetStoreInfo(info)) => info.info.store_id.clone(),
        _ => bail!("internal error: the blueprint stream does not start with its store info"),
    };
    rec.send_blueprint(msgs, BlueprintActivationCommand { blueprint_id, make_active: true, make_default: true });
    Ok(())
}
