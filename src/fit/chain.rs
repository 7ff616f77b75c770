//! Metropolis–Hastings. The landmark chain targets prior × landmarks; the image chain targets
//! prior × landmarks × image with delayed acceptance (Christen & Fox 2005, scalismo-faces'
//! landmark-filtered proposals): a proposal must first pass the prior × landmarks ratio, and only
//! then is the image rendered for the second ratio, image(new) / image(old). The product of the
//! two stages' acceptance keeps the full posterior invariant, and most bad proposals cost no
//! rendering.

use super::params::{Mean, Parameters};
use super::posterior::{Posterior, Terms};
use super::proposals::{self, Proposal};
use crate::error::Result;
use crate::render::sh_light::ShLight;
use rand::Rng;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    Landmarks,
    Image,
}

/// One row of the chain log.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    pub stage: Stage,
    pub step: usize,
    pub proposal: usize,
    /// Passed the prior × landmarks stage.
    pub filtered: bool,
    pub accepted: bool,
    /// Of the chain's current state after this step.
    pub terms: Terms,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Acceptance {
    pub name: String,
    pub proposed: usize,
    /// Passed the landmark filter (image chain; equals `accepted` in the landmark chain).
    pub filtered: usize,
    pub accepted: usize,
}

/// What a chain reports as it goes.
pub trait Observer {
    fn step(
        &self,
        _stage: Stage,
        _step: usize,
        _total: usize,
        _acceptance: f64,
        _log_posterior: f64,
    ) {
    }
}

pub struct Quiet;
impl Observer for Quiet {}

pub struct ChainResult {
    pub last: Parameters,
    pub best: Parameters,
    pub best_terms: Terms,
    pub last_terms: Terms,
    pub steps: Vec<Step>,
    pub acceptance: Vec<Acceptance>,
    /// The mean state over the chain's second half (the first is burn-in).
    pub mean: Mean,
}

impl ChainResult {
    /// This chain continued by `next` (started from this one's last state, same mixture
    /// indices): one log, summed acceptance, the better best.
    pub fn then(mut self, next: ChainResult) -> ChainResult {
        let offset = self.steps.len();
        self.steps.extend(next.steps.into_iter().map(|mut s| {
            s.step += offset;
            s
        }));
        for (a, b) in self.acceptance.iter_mut().zip(next.acceptance) {
            a.proposed += b.proposed;
            a.filtered += b.filtered;
            a.accepted += b.accepted;
        }
        if next.best_terms.total() > self.best_terms.total() {
            self.best = next.best;
            self.best_terms = next.best_terms;
        }
        self.last = next.last;
        self.last_terms = next.last_terms;
        self.mean = next.mean;
        self
    }
}

#[allow(clippy::too_many_arguments)]
pub fn run(
    stage: Stage,
    mixture: &[Proposal],
    start: Parameters,
    steps: usize,
    posterior: &mut Posterior,
    rng: &mut impl Rng,
    light_fit: &mut dyn FnMut(&Parameters) -> Option<ShLight>,
    observer: &dyn Observer,
) -> Result<ChainResult> {
    let mut current = start;
    let mut terms = posterior.filter_terms(&current);
    if stage == Stage::Image {
        terms.image = posterior.image_term(&current)?;
    }
    let score = |t: &Terms| match stage {
        Stage::Landmarks => t.filter(),
        Stage::Image => t.total(),
    };
    let mut best = current.clone();
    let mut best_terms = terms;
    let mut acceptance: Vec<Acceptance> = mixture
        .iter()
        .map(|p| Acceptance {
            name: p.name.clone(),
            ..Default::default()
        })
        .collect();
    let mut log = Vec::with_capacity(steps);
    let mut accepted_total = 0usize;
    let mut mean = Mean::default();
    for step in 0..steps {
        let (i, prop) = proposals::pick(mixture, rng);
        acceptance[i].proposed += 1;
        let (mut filtered, mut accepted) = (false, false);
        if let Some((x, ratio)) = proposals::propose(prop, &current, rng, light_fit) {
            let mut t = posterior.filter_terms(&x);
            let a1 = t.filter() - terms.filter() + ratio;
            if a1 > f64::NEG_INFINITY {
                let u1: f64 = rng.random();
                if u1.ln() < a1 {
                    filtered = true;
                    acceptance[i].filtered += 1;
                    if stage == Stage::Image {
                        t.image = posterior.image_term(&x)?;
                        let a2 = t.image - terms.image;
                        let u2: f64 = rng.random();
                        accepted = u2.ln() < a2;
                    } else {
                        accepted = true;
                    }
                    if accepted {
                        current = x;
                        terms = t;
                    }
                }
            }
        }
        if accepted {
            acceptance[i].accepted += 1;
            accepted_total += 1;
            if score(&terms) > score(&best_terms) {
                best = current.clone();
                best_terms = terms;
            }
        }
        if step >= steps / 2 {
            mean.add(&current);
        }
        log.push(Step {
            stage,
            step,
            proposal: i,
            filtered,
            accepted,
            terms,
        });
        if step % 100 == 99 || step + 1 == steps {
            observer.step(
                stage,
                step + 1,
                steps,
                accepted_total as f64 / (step + 1) as f64,
                score(&terms),
            );
        }
    }
    Ok(ChainResult {
        mean,
        last: current,
        best,
        best_terms,
        last_terms: terms,
        steps: log,
        acceptance,
    })
}
