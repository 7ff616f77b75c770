//! Proposals, as mixtures of Gaussian random walks per parameter block in large / medium / small
//! steps (the original fitting script's design), plus the SH least-squares light proposal.
//!
//! Every random walk is symmetric, so its transition ratio is 1 (ln 0): distance and focal length
//! are walked in log space, where the multiplicative "scaling" moves of the original are symmetric
//! (its log-normal proposal returned −∞ for the ratio), and nothing is truncated (bounds are the
//! prior's, which returns −∞ outside them; the original's truncated Gaussian multiplied its ratio
//! by the variance). The light proposal draws around the least-squares light for the current
//! face, which does not depend on the current light, so it is an independence proposal within
//! the light block with ratio q(old)/q(new).

use super::params::Parameters;
use crate::render::sh_light::{ShLight, COEFFICIENTS};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Block {
    Yaw,
    Pitch,
    Roll,
    /// x, y, in fitting-image pixels at the face's distance.
    Translation,
    /// ln distance with the focal length scaled alike: the face keeps its size, the perspective
    /// changes.
    Distance,
    /// ln focal length: the face's size in the image.
    Focal,
    /// The leading `n` coefficients (all when n = 0).
    Shape(usize),
    Expression(usize),
    Color(usize),
    Light,
    /// Least squares around the current face.
    LightFit,
    ColorTransform,
}

impl Block {
    /// Shape and expression: the face's geometry.
    pub fn is_geometry(&self) -> bool {
        matches!(self, Block::Shape(_) | Block::Expression(_))
    }

    /// Colour, light and colour transform: what the image alone tells.
    pub fn is_appearance(&self) -> bool {
        matches!(
            self,
            Block::Color(_) | Block::Light | Block::LightFit | Block::ColorTransform
        )
    }
}

#[derive(Clone, Debug)]
pub struct Proposal {
    pub name: String,
    pub block: Block,
    pub sigma: f64,
    pub weight: f64,
}

fn p(name: &str, block: Block, sigma: f64, weight: f64) -> Proposal {
    Proposal {
        name: name.into(),
        block,
        sigma,
        weight,
    }
}

/// Pose and model shape: what the landmark chain moves.
pub fn landmark_mixture(expression: bool) -> Vec<Proposal> {
    let mut v = vec![
        p("yaw-large", Block::Yaw, 0.05, 1.0),
        p("yaw-medium", Block::Yaw, 0.01, 2.0),
        p("yaw-small", Block::Yaw, 0.002, 2.0),
        p("pitch-large", Block::Pitch, 0.05, 1.0),
        p("pitch-medium", Block::Pitch, 0.01, 2.0),
        p("pitch-small", Block::Pitch, 0.002, 2.0),
        p("roll-large", Block::Roll, 0.05, 1.0),
        p("roll-medium", Block::Roll, 0.01, 2.0),
        p("roll-small", Block::Roll, 0.002, 2.0),
        p("translation-large", Block::Translation, 5.0, 1.0),
        p("translation-medium", Block::Translation, 1.0, 2.0),
        p("translation-small", Block::Translation, 0.2, 2.0),
        p("distance-large", Block::Distance, 0.1, 0.5),
        p("distance-small", Block::Distance, 0.02, 0.5),
        p("focal-large", Block::Focal, 0.02, 1.0),
        p("focal-medium", Block::Focal, 0.005, 2.0),
        p("focal-small", Block::Focal, 0.001, 1.0),
        p("shape-leading-large", Block::Shape(10), 0.2, 2.0),
        p("shape-leading-small", Block::Shape(10), 0.05, 3.0),
        p("shape-all-medium", Block::Shape(0), 0.05, 2.0),
        p("shape-all-small", Block::Shape(0), 0.01, 2.0),
    ];
    if expression {
        v.extend([
            p("expression-leading-large", Block::Expression(10), 0.2, 1.5),
            p("expression-leading-small", Block::Expression(10), 0.05, 2.0),
            p("expression-all-small", Block::Expression(0), 0.02, 1.5),
        ]);
    }
    v
}

/// Every block, for the image chain.
pub fn image_mixture(expression: bool) -> Vec<Proposal> {
    let mut v = landmark_mixture(expression);
    v.extend([
        p("color-leading-large", Block::Color(10), 0.2, 2.0),
        p("color-leading-small", Block::Color(10), 0.05, 2.0),
        p("color-all-medium", Block::Color(0), 0.05, 2.0),
        p("color-all-small", Block::Color(0), 0.01, 2.0),
        p("light-large", Block::Light, 0.05, 1.0),
        p("light-medium", Block::Light, 0.01, 2.0),
        p("light-small", Block::Light, 0.002, 2.0),
        p("light-least-squares", Block::LightFit, 0.005, 0.5),
        p("color-transform-medium", Block::ColorTransform, 0.02, 1.0),
        p("color-transform-small", Block::ColorTransform, 0.005, 1.0),
    ]);
    v
}

pub fn pick<'a>(mixture: &'a [Proposal], rng: &mut impl Rng) -> (usize, &'a Proposal) {
    let total: f64 = mixture.iter().map(|p| p.weight).sum();
    let mut u = rng.random::<f64>() * total;
    for (i, p) in mixture.iter().enumerate() {
        if u < p.weight {
            return (i, p);
        }
        u -= p.weight;
    }
    (mixture.len() - 1, &mixture[mixture.len() - 1])
}

fn n(rng: &mut impl Rng) -> f64 {
    StandardNormal.sample(rng)
}

fn walk(v: &mut [f64], leading: usize, sigma: f64, rng: &mut impl Rng) {
    let k = if leading == 0 {
        v.len()
    } else {
        leading.min(v.len())
    };
    for x in &mut v[..k] {
        *x += sigma * n(rng);
    }
}

/// ln N(a; centre, σ²) over the 27 light coefficients, without the constant.
fn light_density(a: &ShLight, centre: &ShLight, sigma: f64) -> f64 {
    let mut s = 0.0;
    for j in 0..COEFFICIENTS {
        for c in 0..3 {
            s += (a.coefficients[j][c] - centre.coefficients[j][c]).powi(2);
        }
    }
    -0.5 * s / (sigma * sigma)
}

/// A new state and ln of the transition ratio q(old | new) / q(new | old); None when the proposal
/// cannot be made here (a block the model lacks, a light fit that failed).
pub fn propose(
    proposal: &Proposal,
    current: &Parameters,
    rng: &mut impl Rng,
    light_fit: &mut dyn FnMut(&Parameters) -> Option<ShLight>,
) -> Option<(Parameters, f64)> {
    let mut x = current.clone();
    let s = proposal.sigma;
    let pose = &mut x.scene.pose;
    match proposal.block {
        Block::Yaw => pose.yaw += s * n(rng),
        Block::Pitch => pose.pitch += s * n(rng),
        Block::Roll => pose.roll += s * n(rng),
        Block::Translation => {
            // σ in pixels at the face's distance: the same on-screen step at any distance.
            let mm = s * -pose.translation[2] / x.scene.camera.focal_px();
            pose.translation[0] += mm * n(rng);
            pose.translation[1] += mm * n(rng);
        }
        Block::Distance => {
            let f = (s * n(rng)).exp();
            pose.translation[2] *= f;
            x.scene.camera.focal_length *= f;
        }
        Block::Focal => x.scene.camera.focal_length *= (s * n(rng)).exp(),
        Block::Shape(k) => walk(&mut x.shape, k, s, rng),
        Block::Expression(k) => {
            if x.expression.is_empty() {
                return None;
            }
            walk(&mut x.expression, k, s, rng)
        }
        Block::Color(k) => walk(&mut x.color, k, s, rng),
        Block::Light => {
            // Relative to the ambient level, so the step means the same under any exposure.
            let scale = current.scene.light.coefficients[0]
                .iter()
                .map(|v| v.abs())
                .sum::<f64>()
                / 3.0;
            let scale = scale.max(0.1);
            for c in x.scene.light.coefficients.iter_mut() {
                for v in c.iter_mut() {
                    *v += s * scale * n(rng);
                }
            }
        }
        Block::LightFit => {
            let centre = light_fit(current)?;
            let scale = centre.coefficients[0].iter().map(|v| v.abs()).sum::<f64>() / 3.0;
            let sigma = s * scale.max(0.1);
            let mut l = centre;
            for c in l.coefficients.iter_mut() {
                for v in c.iter_mut() {
                    *v += sigma * n(rng);
                }
            }
            x.scene.light = l;
            let ratio = light_density(&current.scene.light, &centre, sigma)
                - light_density(&l, &centre, sigma);
            return Some((x, ratio));
        }
        Block::ColorTransform => {
            let ct = &mut x.scene.color_transform;
            for c in 0..3 {
                ct.gain[c] += s * n(rng);
                ct.offset[c] += 0.5 * s * n(rng);
            }
            ct.contrast += s * n(rng);
        }
    }
    Some((x, 0.0))
}
