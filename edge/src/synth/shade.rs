//! The shaded RGB image of a synthetic frame: Lambertian surfaces lit by a light at the
//! camera (a head light) plus an ambient term, with one albedo per label.

use nalgebra::Vector3;

use super::raycast::{Hit, PixelLabel};

/// Share of ambient light.
const AMBIENT: f64 = 0.25;

/// Linear-RGB albedo of each label; the skin's is the frame's.
fn albedo(label: PixelLabel, skin: [f64; 3]) -> [f64; 3] {
    match label {
        PixelLabel::Nothing => [0.0, 0.0, 0.0],
        PixelLabel::Bed => [0.55, 0.62, 0.70],
        PixelLabel::Body => skin,
        PixelLabel::Occluder => [0.20, 0.45, 0.30],
    }
}

/// A skin albedo between a light and a dark tone, `t` in `[0, 1]`.
pub fn skin_tone(t: f64) -> [f64; 3] {
    let light = [0.85, 0.66, 0.55];
    let dark = [0.36, 0.23, 0.16];
    let t = t.clamp(0.0, 1.0);
    [0, 1, 2].map(|i| light[i] * (1.0 - t) + dark[i] * t)
}

/// The 8-bit sRGB colour of a pixel whose ray direction is `dir`.
pub fn shade(hit: &Hit, dir: &Vector3<f64>, skin: [f64; 3]) -> [u8; 3] {
    let to_light = -dir.normalize();
    let lambert = hit.normal.dot(&to_light).max(0.0);
    let light = AMBIENT + (1.0 - AMBIENT) * lambert;
    albedo(hit.label, skin).map(|a| {
        let linear = (a * light).clamp(0.0, 1.0);
        // sRGB transfer curve.
        let s = if linear <= 0.003_130_8 {
            12.92 * linear
        } else {
            1.055 * linear.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0).round() as u8
    })
}
