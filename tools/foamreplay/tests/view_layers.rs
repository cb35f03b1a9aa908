//! `view --colour-by` and `view --layers` on a synthetic recording: bubbles of different side
//! numbers get different colours, and the saved .rrd holds the entities of the layers asked for
//! and not the others.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use foamreplay::colouring::{ColourBy, Colouring};
use foamreplay::view::{cell_of, frame_geometry};

const LAYERS: [&str; 3] = ["/foam/layers/velocity", "/foam/layers/strain", "/foam/layers/t1"];

/// The synthetic run, bubble A with 5 sides and B with 7, moving by 0.001 along x each iteration
/// (so that the velocity layer has something to draw).
fn recording(name: &str) -> (Synthetic, PathBuf) {
    let mut s = synthetic(60, 20, 1);
    for f in &mut s.frames {
        let b = f.bubbles.as_mut().unwrap();
        b.sides = vec![5, 7];
        for x in &mut b.centroid_x {
            *x += 0.001 * f.iteration as f64;
        }
    }
    let path = scratch(name).join("run.mcap");
    std::fs::write(&path, write_mcap(&s)).unwrap();
    (s, path)
}

/// The distinct vertex colours of the bubble mesh left of x = 0.4 (bubble A) and right of 0.6
/// (bubble B).
fn colours_by_side(s: &Synthetic, by: ColourBy, samples: &[f64]) -> (Vec<[u8; 4]>, Vec<[u8; 4]>) {
    let (cell, periodic_y) = cell_of(&s.run).unwrap();
    let colouring = Colouring::of_samples(by, samples);
    let g = frame_geometry(&cell, periodic_y, &s.frames[0], &colouring).unwrap();
    let (mut left, mut right) = (Vec::new(), Vec::new());
    for (p, c) in g.mesh_positions.iter().zip(&g.mesh_colors) {
        let rgba = c.to_array();
        let side = if p[0] < 0.4 {
            &mut left
        } else if p[0] > 0.6 {
            &mut right
        } else {
            continue;
        };
        if !side.contains(&rgba) {
            side.push(rgba);
        }
    }
    (left, right)
}

#[test]
fn colour_by_sides_tells_a_five_from_a_seven_sided_bubble() {
    let (s, _) = recording("colour-sides");
    let (a, b) = colours_by_side(&s, ColourBy::Sides, &[5.0, 7.0]);
    assert_eq!((a.len(), b.len()), (1, 1), "one colour per bubble: {a:?} {b:?}");
    assert_ne!(a[0], b[0], "5 and 7 sides");
    let c = Colouring::of_samples(ColourBy::Sides, &[5.0, 7.0]);
    assert_eq!(&a[0][..3], &c.colour(5.0));
    assert_eq!(&b[0][..3], &c.colour(7.0));
    // Areas 0.5 and 0.5: both the centre colour (white) when coloured by area.
    let (a, b) = colours_by_side(&s, ColourBy::Area, &[0.5, 0.5]);
    assert_eq!(a, b);
}

fn save(path: &Path, name: &str, args: &[&str]) -> (PathBuf, String) {
    let rrd = path.parent().unwrap().join(format!("{name}.rrd"));
    let out = foamreplay()
        .arg("view")
        .arg(path)
        .args(["--save", rrd.to_str().unwrap(), "--force"])
        .args(args)
        .output()
        .unwrap();
    assert!(out.status.success(), "{args:?}: {}", text(&out).1);
    (rrd, text(&out).1)
}

#[test]
fn saved_rrd_holds_the_layers_asked_for_and_no_others() {
    let (s, path) = recording("layers");
    if !rerun_cli() {
        return;
    }
    let frames = s.frames.len();
    let (rrd, stderr) = save(&path, "velocity", &["--layers", "velocity", "--colour-by", "sides"]);
    assert!(stderr.contains("coloured by sides"), "{stderr}");
    let rows = rrd_rows(&rrd);
    assert_eq!(rows.get(LAYERS[0]), Some(&frames), "a velocity row per frame: {rows:?}");
    assert!(!rows.contains_key(LAYERS[1]) && !rows.contains_key(LAYERS[2]), "{rows:?}");
    assert!(rows.contains_key("/foam/colour_bar") && rows.contains_key("/foam/colour_bar/labels"), "{rows:?}");

    let (rrd, _) = save(&path, "strain-t1", &["--layers", "strain,t1"]);
    let rows = rrd_rows(&rrd);
    assert!(!rows.contains_key(LAYERS[0]), "{rows:?}");
    assert_eq!(rows.get(LAYERS[1]), Some(&frames), "a strain row per frame: {rows:?}");
    assert_eq!(rows.get(LAYERS[2]), Some(&s.solver.len()), "a T1 row per iteration: {rows:?}");

    let (rrd, _) = save(&path, "none", &[]);
    let rows = rrd_rows(&rrd);
    assert!(LAYERS.iter().all(|l| !rows.contains_key(*l)), "no layer unless asked: {rows:?}");

    let out = foamreplay().arg("view").arg(&path).args(["--save", "x.rrd", "--layers", "speed"]).output().unwrap();
    assert!(!out.status.success());
    assert!(text(&out).1.contains("velocity, strain, t1"), "{}", text(&out).1);
}
