//! The image likelihood of analysis by synthesis (scalismo-faces' independent-pixel evaluator):
//! a pixel the face covers is Gaussian around the rendered colour (σ = 0.043 per channel, colours
//! in [0, 1]); every other pixel is explained by the photo's own colour histogram (25 bins per
//! channel, a density on the colour cube). A face pixel may be hidden by hair, a hand or glasses
//! (prior probability ρ, `occlusion`): its density is the mixture (1 − ρ)·N + ρ·histogram, taken
//! as the larger of the two parts, so an occluder costs at most −ln ρ per pixel instead of
//! pulling the face away. scalismo-faces' collective likelihood counts such a pixel as background
//! at no cost at all (ρ → 1 in the max), which makes covering more pixels never worse than not:
//! the silhouette then grows over whatever background the face can half explain (measured on
//! `bench fit`: with it the image fit loses to the landmarks-only fit on the whole mask).
//!
//! Summing over all pixels, ℓ = Σ_all ℓ_bg + Σ_face (ℓ_face − ℓ_bg): the first sum is fixed for a
//! photo, so an evaluation only visits face pixels and adds the constant.

use image::RgbImage;

/// Bins per channel of the background histogram.
pub const BINS: usize = 25;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelModel {
    /// Per-channel standard deviation of the foreground Gaussian (colours in [0, 1]).
    pub sigma: f64,
    /// Prior probability that a face pixel is occluded (0: every face pixel is face).
    pub occlusion: f64,
}

/// The default occlusion prior: none. On `bench fit` (10 faces, no occluders) any ρ > 0 left the
/// image fit's shape error at or above the landmark fit's (ρ = 0.01: −0.04 ± 0.03 mm on 4 faces,
/// ρ = 1e-4: −0.15 ± 0.31, ρ = 0: −0.40 ± 0.18), and on the astronaut photo (hair over the
/// forehead) ρ = 0 keeps the landmarks within 4.2 % of the inter-ocular distance. Give ρ for
/// photos with hands, glasses or hair over the face.
pub const OCCLUSION: f64 = 0.0;

impl Default for PixelModel {
    fn default() -> Self {
        PixelModel {
            sigma: 0.043,
            occlusion: OCCLUSION,
        }
    }
}

impl PixelModel {
    /// ln of the 3-D Gaussian's normaliser, −3/2 · ln(2πσ²) (the original's integer division made
    /// the −3/2 a −1).
    pub fn foreground_constant(&self) -> f64 {
        -1.5 * (2.0 * std::f64::consts::PI * self.sigma * self.sigma).ln()
    }

    /// ln N(observed | rendered, σ²I).
    pub fn foreground(&self, rendered: [f64; 3], observed: [f64; 3]) -> f64 {
        let d2: f64 = (0..3).map(|c| (rendered[c] - observed[c]).powi(2)).sum();
        self.foreground_constant() - d2 / (2.0 * self.sigma * self.sigma)
    }

    /// What a face pixel adds to ℓ beyond the background it replaces: ln of the larger part of
    /// (1 − ρ)·N + ρ·histogram, minus ln histogram.
    pub fn face_term(&self, foreground: f64, background: f64) -> f64 {
        if self.occlusion > 0.0 {
            (foreground + (1.0 - self.occlusion).ln()).max(background + self.occlusion.ln())
                - background
        } else {
            foreground - background
        }
    }

    /// A one-line error for a ρ outside [0, 1).
    pub fn check(&self) -> Result<(), String> {
        if (0.0..1.0).contains(&self.occlusion) {
            Ok(())
        } else {
            Err(format!(
                "the occlusion prior (--occlusion) is a probability in [0, 1), not {}",
                self.occlusion
            ))
        }
    }
}

/// A photo prepared for evaluation: colours in [0, 1] and the background log-density per pixel.
#[derive(Clone, Debug)]
pub struct Target {
    pub width: u32,
    pub height: u32,
    /// Row-major RGB in [0, 1].
    pub colors: Vec<[f32; 3]>,
    /// ln of the histogram density at each pixel's colour.
    pub background: Vec<f32>,
    /// Σ over all pixels of `background` (f64).
    pub background_sum: f64,
}

impl Target {
    pub fn new(photo: &RgbImage) -> Self {
        Target::with_background(photo, &[])
    }

    /// As `new`, the background histogram counting only the pixels where `counted` is true (the
    /// photo's background rather than the face: `fit::background`), with one pseudo-count per
    /// bin so a face colour the background lacks has a finite density. With fewer than a tenth
    /// of the pixels counted (or `counted` not one per pixel), every pixel counts, no pseudo-count.
    pub fn with_background(photo: &RgbImage, counted: &[bool]) -> Self {
        let (width, height) = photo.dimensions();
        let colors: Vec<[f32; 3]> = photo
            .pixels()
            .map(|p| p.0.map(|v| v as f32 / 255.0))
            .collect();
        let enough = counted.len() == colors.len()
            && counted.iter().filter(|&&c| c).count() * 10 >= counted.len();
        let background = if enough {
            let kept: Vec<[f32; 3]> = colors
                .iter()
                .zip(counted)
                .filter_map(|(c, &k)| k.then_some(*c))
                .collect();
            background_log_density_of(&kept, &colors, 1.0)
        } else {
            background_log_density(&colors)
        };
        let background_sum = background.iter().map(|&v| v as f64).sum();
        Target {
            width,
            height,
            colors,
            background,
            background_sum,
        }
    }

    pub fn pixels(&self) -> usize {
        self.colors.len()
    }
}

fn bin(v: f32) -> usize {
    ((v * BINS as f32) as usize).min(BINS - 1)
}

/// ln of the RGB-histogram density (count / (N · bin volume)) at each colour. Every colour lies
/// in a bin it fills itself, so no density is 0.
pub fn background_log_density(colors: &[[f32; 3]]) -> Vec<f32> {
    background_log_density_of(colors, colors, 0.0)
}

/// ln of the density at each of `at` of the histogram of `sample` with `prior` pseudo-counts
/// per bin.
fn background_log_density_of(sample: &[[f32; 3]], at: &[[f32; 3]], prior: f64) -> Vec<f32> {
    let bins = BINS * BINS * BINS;
    let mut counts = vec![0u32; bins];
    let index = |c: &[f32; 3]| (bin(c[0]) * BINS + bin(c[1])) * BINS + bin(c[2]);
    for c in sample {
        counts[index(c)] += 1;
    }
    let volume = (1.0 / BINS as f64).powi(3);
    let n = sample.len() as f64 + prior * bins as f64;
    at.iter()
        .map(|c| ((counts[index(c)] as f64 + prior) / (n * volume)).ln() as f32)
        .collect()
}

/// ln of an isotropic 2-D Gaussian (σ in pixels) for a landmark at `fitted` observed at `target`.
pub fn landmark(fitted: [f64; 2], target: [f64; 2], sigma: f64) -> f64 {
    let d2 = (fitted[0] - target[0]).powi(2) + (fitted[1] - target[1]).powi(2);
    -(2.0 * std::f64::consts::PI * sigma * sigma).ln() - d2 / (2.0 * sigma * sigma)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A photo a quarter skin (the face) and three quarters sky: counting only the sky, a skin
    /// pixel has the pseudo-count's density and a sky pixel nearly all of the histogram's mass.
    #[test]
    fn background_from_the_counted_pixels_only() {
        let (w, h) = (40u32, 40u32);
        let face = |x: u32, y: u32| x < 20 && y < 20;
        let photo = RgbImage::from_fn(w, h, |x, y| {
            image::Rgb(if face(x, y) {
                [200, 150, 120]
            } else {
                [40, 90, 220]
            })
        });
        let counted: Vec<bool> = (0..w * h).map(|i| !face(i % w, i / w)).collect();
        let t = Target::with_background(&photo, &counted);
        let bins = (BINS * BINS * BINS) as f64;
        let volume = 1.0 / bins;
        let n = 1200.0 + bins;
        let skin = (1.0 / (n * volume)).ln();
        let sky = (1201.0 / (n * volume)).ln();
        assert!(
            (t.background[0] as f64 - skin).abs() < 1e-4,
            "{} vs {skin}",
            t.background[0]
        );
        assert!((t.background[(w * h - 1) as usize] as f64 - sky).abs() < 1e-4);
        let sum = 400.0 * skin + 1200.0 * sky;
        assert!((t.background_sum - sum).abs() < 1e-2 * sum.abs());
        // Counting every pixel, skin is a quarter of the photo and far denser than that.
        let all = Target::new(&photo);
        assert!(all.background[0] > t.background[0] + 5.0);
        // Too few counted pixels: every pixel counts.
        let few: Vec<bool> = (0..w * h).map(|i| i < 100).collect();
        assert_eq!(
            Target::with_background(&photo, &few).background,
            all.background
        );
    }

    #[test]
    fn normalisers_integrate_to_one() {
        // Foreground: the density integrates to 1 over R³ (numerically along one axis, the
        // others' factors are the 1-D Gaussian's, so compare ln values at the centre).
        let m = PixelModel::default();
        let s = m.sigma;
        let one_d = -(0.5) * (2.0 * std::f64::consts::PI * s * s).ln();
        assert!((m.foreground([0.5; 3], [0.5; 3]) - 3.0 * one_d).abs() < 1e-12);
        // The histogram density integrates to 1 over the unit cube: Σ_bins count/(N·V)·V = 1.
        let colors: Vec<[f32; 3]> = (0..1000)
            .map(|i| [(i % 10) as f32 / 10.0, (i / 10 % 10) as f32 / 10.0, 0.99])
            .collect();
        let ln = background_log_density(&colors);
        // Each of 100 colours fills its own bin with 10 pixels: density 10/(1000·25⁻³).
        let want = (10.0 / (1000.0 * (1.0f64 / 25.0).powi(3))).ln();
        assert!(ln.iter().all(|&v| (v as f64 - want).abs() < 1e-5));
        // Landmarks: the 2-D normaliser.
        let l = landmark([3.0, 4.0], [0.0, 0.0], 4.0);
        let want = -(2.0 * std::f64::consts::PI * 16.0).ln() - 25.0 / 32.0;
        assert!((l - want).abs() < 1e-12);
    }

    #[test]
    fn occlusion_bounds_what_a_bad_face_pixel_costs() {
        let m = PixelModel {
            occlusion: 0.01,
            ..Default::default()
        };
        let bg = 2.0;
        let far = m.foreground([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        assert!((m.face_term(far, bg) - m.occlusion.ln()).abs() < 1e-12);
        let near = m.foreground([0.5; 3], [0.5; 3]);
        let want = near + (1.0 - m.occlusion).ln() - bg;
        assert!((m.face_term(near, bg) - want).abs() < 1e-12);
        // The max is within ln 2 of the mixture's exact ln.
        for fg in [
            -5.0,
            1.0,
            2.0 + (m.occlusion / (1.0 - m.occlusion)).ln(),
            4.0,
        ] {
            let exact = ((1.0 - m.occlusion) * f64::exp(fg) + m.occlusion * f64::exp(bg)).ln() - bg;
            let t = m.face_term(fg, bg);
            assert!(
                t <= exact && exact - t <= 2f64.ln() + 1e-12,
                "{fg}: {t} vs {exact}"
            );
        }
        let strict = PixelModel {
            occlusion: 0.0,
            ..m
        };
        assert_eq!(strict, PixelModel::default());
        assert!(strict.face_term(far, bg) < -100.0);
        assert!(PixelModel {
            occlusion: 1.0,
            ..m
        }
        .check()
        .is_err());
        assert!(m.check().is_ok());
    }
}
