//! What the viewer colours the bubbles by (`view --colour-by`): the pressure minus its frame's
//! mean (the default), the side number, or the area, each on the diverging blue - white - red
//! map of the field pictures about a centre (0, six sides, the mean area), saturating at a half
//! range taken from the recording, with a colour bar labelled in the quantity's unit.

use foamproto::v1::Frame;

use crate::colormap::diverging;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
pub enum ColourBy {
    /// Bubble pressure minus its frame's mean (tension per length).
    Pressure,
    /// Number of sides (films) of the bubble; white at 6.
    Sides,
    /// Bubble area; white at the mean area.
    Area,
}

impl ColourBy {
    pub fn name(self) -> &'static str {
        match self {
            ColourBy::Pressure => "pressure",
            ColourBy::Sides => "sides",
            ColourBy::Area => "area",
        }
    }

    /// The colour bar's title: the quantity and its unit.
    pub fn label(self) -> &'static str {
        match self {
            ColourBy::Pressure => "p - <p> (gamma/L)",
            ColourBy::Sides => "sides (films per bubble)",
            ColourBy::Area => "bubble area (L^2)",
        }
    }

    /// Each bubble's value in a frame (the pressure minus the frame's mean); empty if the frame
    /// does not record it for every bubble.
    pub fn values(self, frame: &Frame) -> Vec<f64> {
        let Some(b) = &frame.bubbles else { return Vec::new() };
        match self {
            ColourBy::Pressure => {
                let mean = b.pressure.iter().sum::<f64>() / b.pressure.len().max(1) as f64;
                b.pressure.iter().map(|p| p - mean).collect()
            }
            ColourBy::Sides => b.sides.iter().map(|&n| n as f64).collect(),
            ColourBy::Area => b.area.clone(),
        }
    }
}

/// The colour scale of the bubbles: white at `centre`, saturating at `centre +- half`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Colouring {
    pub by: ColourBy,
    pub centre: f64,
    pub half: f64,
}

/// The 98th percentile of `values` (0 if there is none).
fn percentile_98(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    values[((values.len() - 1) as f64 * 0.98) as usize]
}

impl Colouring {
    /// The scale for bubble values sampled over the recording: pressure about 0 and area about
    /// the mean, each out to the 98th percentile of the distance from the centre (the area at
    /// least 1 % of the mean either side, so that a monodisperse foam's round-off stays white);
    /// sides about 6, out to 3 (3 and 9 sides saturate), so that one side more or less is always
    /// visible.
    pub fn of_samples(by: ColourBy, samples: &[f64]) -> Colouring {
        let finite: Vec<f64> = samples.iter().copied().filter(|v| v.is_finite()).collect();
        let centre = match by {
            ColourBy::Pressure => 0.0,
            ColourBy::Sides => 6.0,
            ColourBy::Area => finite.iter().sum::<f64>() / finite.len().max(1) as f64,
        };
        let spread = || percentile_98(&mut finite.iter().map(|v| (v - centre).abs()).collect::<Vec<_>>());
        let half = match by {
            ColourBy::Sides => 3.0,
            ColourBy::Pressure => spread(),
            ColourBy::Area => spread().max(0.01 * centre.abs()),
        };
        // No spread at all (no samples, or all at the centre): any positive scale will do.
        let half = if half > 0.0 && half.is_finite() { half } else { 1.0 };
        Colouring { by, centre, half }
    }

    pub fn colour(&self, value: f64) -> [u8; 3] {
        diverging(value - self.centre, self.half)
    }

    /// The colour bar's three labelled values: the two ends and the centre.
    pub fn ticks(&self) -> [f64; 3] {
        [self.centre - self.half, self.centre, self.centre + self.half]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_are_centred_where_the_quantity_is_neutral() {
        let c = Colouring::of_samples(ColourBy::Sides, &[5.0, 6.0, 7.0]);
        assert_eq!(c.ticks(), [3.0, 6.0, 9.0]);
        assert_ne!(c.colour(5.0), c.colour(7.0));
        assert_eq!(c.colour(6.0), diverging(0.0, 1.0));
        let a = Colouring::of_samples(ColourBy::Area, &[1.0, 2.0, 3.0]);
        assert_eq!((a.centre, a.half), (2.0, 1.0));
        // Equal areas up to round-off: white, the scale 1 % of the mean.
        let a = Colouring::of_samples(ColourBy::Area, &[0.5, 0.5 + 1e-15, 0.5 - 1e-15]);
        assert!((a.half - 0.005).abs() < 1e-12, "{a:?}");
        assert_eq!(a.colour(0.5 + 1e-15), diverging(0.0, 1.0));
        let p = Colouring::of_samples(ColourBy::Pressure, &[]);
        assert_eq!((p.centre, p.half), (0.0, 1.0));
    }
}
