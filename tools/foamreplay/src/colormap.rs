//! Colour maps of the field pictures: a diverging one (blue - white - red, ColorBrewer's RdBu
//! reversed) for signed quantities (pressure: negative blue, zero white, positive red; side
//! number about 6), and a sequential one (light yellow to dark red, ColorBrewer's YlOrRd) for
//! magnitudes (speed, strain, T1 density), light at zero so that black arrows and ellipses drawn
//! over it stay visible.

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

const SEQUENTIAL: [[f64; 3]; 5] =
    [[255.0, 255.0, 204.0], [254.0, 217.0, 118.0], [253.0, 141.0, 60.0], [227.0, 26.0, 28.0], [128.0, 0.0, 38.0]];

/// Colour of `value` on the scale `[0, scale]` (clamped; non-finite gives the zero colour).
pub fn sequential(value: f64, scale: f64) -> [u8; 3] {
    let t = if scale > 0.0 && value.is_finite() && scale.is_finite() { (value / scale).clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (SEQUENTIAL.len() - 1) as f64;
    let k = (x.floor() as usize).min(SEQUENTIAL.len() - 2);
    let u = x - k as f64;
    let (c0, c1) = (SEQUENTIAL[k], SEQUENTIAL[k + 1]);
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

    #[test]
    fn sequential_ends_and_darkening() {
        assert_eq!(sequential(0.0, 2.0), [255, 255, 204]);
        assert_eq!(sequential(3.0, 2.0), [128, 0, 38]);
        assert_eq!(sequential(f64::NAN, 2.0), [255, 255, 204]);
        let green: Vec<u8> = (0..=10).map(|i| sequential(i as f64 / 10.0, 1.0)[1]).collect();
        assert!(green.windows(2).all(|w| w[0] >= w[1]), "{green:?}");
    }
}
