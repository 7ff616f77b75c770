//! Lambertian spherical-harmonics illumination, bands 0–2 (9 coefficients per colour channel), as
//! scalismo-faces' `SphericalHarmonicsLight`.
//!
//! Convention, written down because every implementation differs in it:
//! - basis: the orthonormal real SH on the unit sphere (∫ Y_i Y_j dω = δ_ij), in the order
//!   (l, m) = (0,0), (1,−1), (1,0), (1,1), (2,−2), (2,−1), (2,0), (2,1), (2,2), i.e.
//!   Y₀ = ½√(1/π), Y₁ = √(3/4π)·y, Y₂ = √(3/4π)·z, Y₃ = √(3/4π)·x, Y₄ = ½√(15/π)·xy,
//!   Y₅ = ½√(15/π)·yz, Y₆ = ¼√(5/π)·(3z² − 1), Y₇ = ½√(15/π)·xz, Y₈ = ¼√(15/π)·(x² − y²);
//! - the coefficients c_j describe the incoming radiance L(ω) = Σ c_j Y_j(ω), with ω in eye space
//!   (the camera's frame: x right, y up, z towards the camera), so a light stays put when the head
//!   turns;
//! - a Lambertian surface of albedo a with normal n reflects a/π · E(n), where the irradiance
//!   E(n) = ∫ L(ω) max(0, n·ω) dω = Σ A_l c_j Y_j(n) with A₀ = π, A₁ = 2π/3, A₂ = π/4 (exact for
//!   band-limited L, Funk–Hecke). So the shaded colour is a ⊙ Σ (A_l/π) c_j Y_j(n), and a white
//!   ambient light of radiance 1 (c₀ = √(4π), the rest 0) shows the albedo itself.

use serde::{Deserialize, Serialize};

pub const COEFFICIENTS: usize = 9;

/// Band of each coefficient.
const BAND: [usize; COEFFICIENTS] = [0, 1, 1, 1, 2, 2, 2, 2, 2];

/// A_l / π for the bands.
pub const LAMBERT: [f64; 3] = [1.0, 2.0 / 3.0, 0.25];

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShLight {
    /// `coefficients[j] = [r, g, b]` of basis function j.
    pub coefficients: [[f64; 3]; COEFFICIENTS],
}

impl Default for ShLight {
    fn default() -> Self {
        Self::ambient(1.0)
    }
}

/// The 9 basis functions at unit direction n.
pub fn basis(n: [f64; 3]) -> [f64; COEFFICIENTS] {
    let c = constants();
    let p = polynomial(n);
    std::array::from_fn(|j| c[j] * p[j])
}

/// The constant factor of each basis function (its polynomial part is in `basis`).
fn constants() -> [f64; COEFFICIENTS] {
    let pi = std::f64::consts::PI;
    let c0 = 0.5 * (1.0 / pi).sqrt();
    let c1 = (3.0 / (4.0 * pi)).sqrt();
    let c2 = 0.5 * (15.0 / pi).sqrt();
    let c3 = 0.25 * (5.0 / pi).sqrt();
    let c4 = 0.25 * (15.0 / pi).sqrt();
    [c0, c1, c1, c1, c2, c2, c3, c2, c4]
}

/// The constant of each basis function times its Lambert factor: with these, the shader's
/// polynomial (1, y, z, x, xy, yz, 3z² − 1, xz, x² − y²) gives the shading.
pub fn lambert_constants() -> [f64; COEFFICIENTS] {
    let c = constants();
    std::array::from_fn(|j| c[j] * LAMBERT[BAND[j]])
}

/// The polynomial part of the basis at n (see [`lambert_constants`]): in f64 for the basis, in
/// f32 for the shader's twin.
pub fn polynomial<T>(n: [T; 3]) -> [T; COEFFICIENTS]
where
    T: Copy + From<f32> + std::ops::Mul<Output = T> + std::ops::Sub<Output = T>,
{
    let [x, y, z] = n;
    let one = T::from(1.0);
    [
        one,
        y,
        z,
        x,
        x * y,
        y * z,
        T::from(3.0) * z * z - one,
        x * z,
        x * x - y * y,
    ]
}

/// Basis functions with the Lambert factors A_l/π folded in: shading = Σ c_j · kernel_j(n).
pub fn lambert_basis(n: [f64; 3]) -> [f64; COEFFICIENTS] {
    let mut b = basis(n);
    for (j, v) in b.iter_mut().enumerate() {
        *v *= LAMBERT[BAND[j]];
    }
    b
}

impl ShLight {
    /// Uniform white light of radiance `r` from every direction.
    pub fn ambient(r: f64) -> Self {
        let mut coefficients = [[0.0; 3]; COEFFICIENTS];
        coefficients[0] = [r * (4.0 * std::f64::consts::PI).sqrt(); 3];
        ShLight { coefficients }
    }

    /// An ambient light with a random direction and a little colour and second-order structure:
    /// the lights of the synthetic photos (`bench fit`, `bench fit-scans`, the landmark mapping).
    pub fn random(rng: &mut impl rand::Rng) -> Self {
        let mut light = ShLight::ambient(rng.random_range(0.7..1.1));
        for j in 1..4 {
            let v = rng.random_range(-0.5..0.5);
            light.coefficients[j] = [
                v,
                v * rng.random_range(0.9..1.1),
                v * rng.random_range(0.85..1.1),
            ];
        }
        for j in 4..9 {
            let v = rng.random_range(-0.1..0.1);
            light.coefficients[j] = [v; 3];
        }
        light
    }

    /// What a white Lambertian surface with unit normal `n` reflects (RGB).
    pub fn shading(&self, n: [f64; 3]) -> [f64; 3] {
        let k = lambert_basis(n);
        let mut s = [0.0; 3];
        for j in 0..COEFFICIENTS {
            for c in 0..3 {
                s[c] += self.coefficients[j][c] * k[j];
            }
        }
        s
    }

    /// Least-squares light for observed colours: each sample is (albedo, unit normal, observed
    /// RGB) and the light minimises Σ |albedo ⊙ shading(n) − observed|² + ridge·|c|², channel by
    /// channel. None when the normals do not determine the 9 coefficients (e.g. too few samples).
    pub fn fit(samples: &[([f64; 3], [f64; 3], [f64; 3])], ridge: f64) -> Option<Self> {
        if samples.len() < COEFFICIENTS {
            return None;
        }
        let mut coefficients = [[0.0; 3]; COEFFICIENTS];
        for c in 0..3 {
            let mut a = [[0.0; COEFFICIENTS]; COEFFICIENTS];
            let mut b = [0.0; COEFFICIENTS];
            for (albedo, n, observed) in samples {
                let k = lambert_basis(*n);
                for i in 0..COEFFICIENTS {
                    let ki = albedo[c] * k[i];
                    b[i] += ki * observed[c];
                    for j in 0..COEFFICIENTS {
                        a[i][j] += ki * albedo[c] * k[j];
                    }
                }
            }
            for (i, row) in a.iter_mut().enumerate() {
                row[i] += ridge;
            }
            let x = crate::dense::solve(a, b)?;
            for j in 0..COEFFICIENTS {
                coefficients[j][c] = x[j];
            }
        }
        Some(ShLight { coefficients })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn unit(theta: f64, phi: f64) -> [f64; 3] {
        [
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        ]
    }

    #[test]
    fn basis_is_orthonormal_on_the_sphere() {
        let (nt, np) = (200, 400);
        let mut g = [[0.0; COEFFICIENTS]; COEFFICIENTS];
        for i in 0..nt {
            let t = (i as f64 + 0.5) * PI / nt as f64;
            for k in 0..np {
                let p = (k as f64 + 0.5) * 2.0 * PI / np as f64;
                let w = t.sin() * (PI / nt as f64) * (2.0 * PI / np as f64);
                let y = basis(unit(t, p));
                for a in 0..COEFFICIENTS {
                    for b in 0..COEFFICIENTS {
                        g[a][b] += w * y[a] * y[b];
                    }
                }
            }
        }
        for a in 0..COEFFICIENTS {
            for b in 0..COEFFICIENTS {
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((g[a][b] - want).abs() < 1e-3, "{a},{b}: {}", g[a][b]);
            }
        }
    }

    /// The closed form E(n)/π against the irradiance integral ∫ L(ω) max(0, n·ω) dω / π done by
    /// quadrature, for a random band-limited light.
    #[test]
    fn shading_is_the_irradiance_integral_of_the_radiance() {
        let mut light = ShLight::ambient(0.0);
        for (j, c) in light.coefficients.iter_mut().enumerate() {
            *c = [
                0.9 - 0.13 * j as f64,
                0.2 * ((j * 7) % 5) as f64 - 0.4,
                0.05 * j as f64,
            ];
        }
        let (nt, np) = (300, 600);
        for n in [
            [0.0, 0.0, 1.0],
            [0.6, -0.48, 0.64],
            [-1.0, 0.0, 0.0],
            [0.0, -0.8, -0.6],
        ] {
            let mut e = [0.0; 3];
            for i in 0..nt {
                let t = (i as f64 + 0.5) * PI / nt as f64;
                for k in 0..np {
                    let p = (k as f64 + 0.5) * 2.0 * PI / np as f64;
                    let w = unit(t, p);
                    let cos = (n[0] * w[0] + n[1] * w[1] + n[2] * w[2]).max(0.0);
                    let y = basis(w);
                    let dw = t.sin() * (PI / nt as f64) * (2.0 * PI / np as f64);
                    for c in 0..3 {
                        let l: f64 = (0..COEFFICIENTS)
                            .map(|j| light.coefficients[j][c] * y[j])
                            .sum();
                        e[c] += l * cos * dw / PI;
                    }
                }
            }
            let s = light.shading(n);
            for c in 0..3 {
                assert!(
                    (s[c] - e[c]).abs() < 1e-3,
                    "{n:?} {c}: {} vs {}",
                    s[c],
                    e[c]
                );
            }
        }
        // White ambient light of radiance 1 reflects the albedo.
        let s = ShLight::ambient(1.0).shading([0.3, 0.4, -0.866]);
        assert!(s.iter().all(|v| (v - 1.0).abs() < 1e-12));
    }

    #[test]
    fn least_squares_recovers_the_light_from_shaded_samples() {
        let mut truth = ShLight::ambient(0.8);
        truth.coefficients[3] = [0.5, 0.4, 0.3];
        truth.coefficients[2] = [0.2, 0.2, 0.25];
        truth.coefficients[6] = [-0.1, 0.0, 0.1];
        let mut samples = vec![];
        for i in 0..40 {
            for k in 0..20 {
                let n = unit(0.1 + 1.4 * i as f64 / 40.0, k as f64 * 0.31);
                let albedo = [0.7, 0.5 + 0.01 * k as f64, 0.4];
                let s = truth.shading(n);
                samples.push((
                    albedo,
                    n,
                    [albedo[0] * s[0], albedo[1] * s[1], albedo[2] * s[2]],
                ));
            }
        }
        let fit = ShLight::fit(&samples, 0.0).unwrap();
        for j in 0..COEFFICIENTS {
            for c in 0..3 {
                assert!((fit.coefficients[j][c] - truth.coefficients[j][c]).abs() < 1e-8);
            }
        }
        assert!(ShLight::fit(&samples[..5], 0.0).is_none());
    }
}
