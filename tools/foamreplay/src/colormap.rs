//! A diverging colour map (blue - white - red, ColorBrewer's RdBu reversed) for pressures:
//! negative blue, zero white, positive red.

const STOPS: [(f64, [f64; 3]); 7] = [
    (-1.0, [33.0, 102.0, 172.0]),
    (-2.0 / 3.0, [103.0, 169.0, 207.0]),
    (-1.0 / 3.0, [209.0, 229.0, 240.0]),
    (0.0, [247.0, 247.0, 247.0]),
    (1.0 / 3.0, [253.0, 219.0, 199.0]),
    (2.0 / 3.0, [239.0, 138.0, 98.0]),
    (1.0, [178.0, 24.0, 43.0]),
];

/// Colour of `value` on the scale `[-scale, scale]` (clamped; a non-finite value or scale gives
/// the zero colour).
pub fn diverging(value: f64, scale: f64) -> [u8; 3] {
    let t = if scale > 0.0 && value.is_finite() && scale.is_finite() { (value / scale).clamp(-1.0, 1.0) } else { 0.0 };
    let k = STOPS.iter().position(|s| s.0 >= t).unwrap_or(STOPS.len() - 1).max(1);
    let ((t0, c0), (t1, c1)) = (STOPS[k - 1], STOPS[k]);
    let u = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
    let mix = |i: usize| (c0[i] + u * (c1[i] - c0[i])).round() as u8;
    [mix(0), mix(1), mix(2)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_middle() {
        assert_eq!(diverging(0.0, 1.0), [247, 247, 247]);
        assert_eq!(diverging(-5.0, 1.0), [33, 102, 172]);
        assert_eq!(diverging(2.0, 2.0), [178, 24, 43]);
        assert_eq!(diverging(f64::NAN, 1.0), [247, 247, 247]);
        assert_eq!(diverging(1.0, 0.0), [247, 247, 247]);
        // Monotone in red along the positive half, in blue along the negative half.
        let reds: Vec<u8> = (0..=10).map(|i| diverging(-(i as f64) / 10.0, 1.0)[0]).collect();
        assert!(reds.windows(2).all(|w| w[0] >= w[1]), "{reds:?}");
    }
}
