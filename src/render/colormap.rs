//! The distance colour map shared by pictures, the batch report and the viewer.

/// Distance heat map: blue (0) → green → yellow → red (≥ `max`).
pub fn heat(d: f64, max: f64) -> [f32; 3] {
    let t = (d / max).clamp(0.0, 1.0) as f32;
    let stops = [
        [0.1, 0.2, 0.9],
        [0.1, 0.8, 0.3],
        [0.95, 0.9, 0.1],
        [0.9, 0.1, 0.1],
    ];
    let x = t * 3.0;
    let i = (x.floor() as usize).min(2);
    let f = x - i as f32;
    let (a, b) = (stops[i], stops[i + 1]);
    [
        a[0] + f * (b[0] - a[0]),
        a[1] + f * (b[1] - a[1]),
        a[2] + f * (b[2] - a[2]),
    ]
}
