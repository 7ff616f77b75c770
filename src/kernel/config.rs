//! Prior configuration files (TOML): which kernels, at which scales, in which regions, how
//! symmetric. Users describe a face prior here, not in code; `assets/face-prior.toml` holds the
//! paper's defaults and documents every field.

use super::region::Region;
use super::Kernel;
use crate::error::{Error, Result};
use crate::landmarks::Landmark;
use serde::Deserialize;
use std::path::Path;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PriorConfig {
    /// Kernel terms, summed.
    #[serde(rename = "term")]
    pub terms: Vec<Term>,
    #[serde(default, rename = "region")]
    pub regions: Vec<RegionRule>,
    /// Fall-off ρ (mm) of every region indicator w = exp(−d²/ρ²).
    #[serde(default = "default_falloff")]
    pub region_falloff: f64,
    pub symmetry: Option<Symmetry>,
}

fn default_falloff() -> f64 {
    40.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "lowercase")]
pub enum Term {
    /// scale² · exp(−r²/σ²) · I (scalismo's GaussianKernel3D(sigma, scale)).
    Gaussian {
        sigma: f64,
        scale: f64,
        #[serde(default)]
        regions: Vec<String>,
    },
    /// scale · BSplineKernel3D(3, level) · I (knot spacing 2^−level mm; scale multiplies, as in
    /// scalismo's face kernel).
    Bspline {
        level: i32,
        scale: f64,
        #[serde(default)]
        regions: Vec<String>,
    },
}

/// A region: balls of `radius` mm around the listed reference landmarks.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegionRule {
    pub name: String,
    pub landmarks: Vec<String>,
    pub radius: f64,
}

/// final = weight · k_sym + (1 − weight) · k, with k_sym(x, y) = k(x, y) + R k(x, ȳ).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Symmetry {
    pub weight: f64,
    #[serde(default = "default_normal")]
    pub normal: [f64; 3],
    #[serde(default)]
    pub offset: f64,
}

fn default_normal() -> [f64; 3] {
    [1.0, 0.0, 0.0]
}

impl PriorConfig {
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::file(path, e))?;
        Self::parse(&text).map_err(|e| e.in_file(path))
    }

    pub fn parse(text: &str) -> Result<Self> {
        let c: PriorConfig =
            toml::from_str(text).map_err(|e| Error::config(e.message().to_string()))?;
        if c.terms.is_empty() {
            return Err(Error::config("the prior has no [[term]]"));
        }
        c.check_ranges()?;
        Ok(c)
    }

    /// Every number within what a face in millimetres can use: a σ of 1e-300 mm or a mirror plane
    /// 1e9 mm away is a typo, refused here (naming the field) rather than turning into NaN later.
    fn check_ranges(&self) -> Result<()> {
        let within = |what: String, v: f64, lo: f64, hi: f64| {
            // 1e-300 as itself, not as 300 digits.
            let num = |x: f64| {
                if x == 0.0 || (1e-3..1e7).contains(&x.abs()) {
                    format!("{x}")
                } else {
                    format!("{x:e}")
                }
            };
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(Error::config(format!(
                    "{what} must lie in [{}, {}], got {}",
                    num(lo),
                    num(hi),
                    num(v)
                )))
            }
        };
        for (i, t) in self.terms.iter().enumerate() {
            match *t {
                Term::Gaussian { sigma, scale, .. } => {
                    within(
                        format!("term {} (gaussian): sigma (mm)", i + 1),
                        sigma,
                        1e-3,
                        1e6,
                    )?;
                    within(
                        format!("term {} (gaussian): scale", i + 1),
                        scale,
                        1e-9,
                        1e6,
                    )?;
                }
                Term::Bspline { level, scale, .. } => {
                    if !(-20..=20).contains(&level) {
                        return Err(Error::config(format!(
                            "term {} (b-spline): level must lie in [-20, 20] (knot spacing 2^-level mm), got {level}",
                            i + 1
                        )));
                    }
                    within(
                        format!("term {} (b-spline level {level}): scale", i + 1),
                        scale,
                        1e-9,
                        1e6,
                    )?;
                }
            }
        }
        for r in &self.regions {
            within(
                format!("region '{}': radius (mm)", r.name),
                r.radius,
                0.0,
                1e4,
            )?;
        }
        within("region_falloff (mm)".into(), self.region_falloff, 1e-3, 1e4)?;
        if let Some(s) = &self.symmetry {
            within("symmetry weight".into(), s.weight, 0.0, 1.0)?;
            for v in s.normal {
                within("symmetry normal".into(), v, -1e6, 1e6)?;
            }
            // A zero normal is `kernel`'s "no direction"; a vanishing one scales the offset away.
            let len = s.normal.iter().map(|v| v * v).sum::<f64>().sqrt();
            if len > 0.0 {
                within("symmetry normal's length".into(), len, 1e-6, 1e6)?;
            }
            within("symmetry offset (mm)".into(), s.offset, -1e4, 1e4)?;
        }
        Ok(())
    }

    /// Whether building the kernel needs reference landmarks.
    pub fn needs_landmarks(&self) -> bool {
        self.terms.iter().any(|t| !t.regions().is_empty())
    }

    /// The kernel, with regions placed by the reference landmarks (only needed if a term uses
    /// regions). Errors name what is wrong: an unknown region, a missing landmark, a non-positive
    /// scale, a symmetry weight outside [0, 1].
    pub fn kernel(&self, landmarks: Option<&[Landmark]>) -> Result<Kernel> {
        let mut sum = Vec::new();
        for (i, t) in self.terms.iter().enumerate() {
            let base = match *t {
                Term::Gaussian { sigma, scale, .. } => Kernel::gaussian(sigma, scale),
                Term::Bspline { level, scale, .. } => {
                    if !(scale.is_finite() && scale > 0.0) {
                        return Err(Error::config(format!(
                            "term {} (b-spline level {level}): scale must be positive, got {scale}",
                            i + 1
                        )));
                    }
                    scale * Kernel::bspline(level)
                }
            };
            base.validate()
                .map_err(|e| Error::config(format!("term {}: {e}", i + 1)))?;
            let names = t.regions();
            let k = if names.is_empty() {
                base
            } else {
                Kernel::weighted(self.region(names, landmarks)?, base)
            };
            sum.push(k);
        }
        let k = if sum.len() == 1 {
            sum.pop().expect("one term")
        } else {
            Kernel::Sum(sum)
        };
        let k = match &self.symmetry {
            None => k,
            Some(s) => {
                if !(0.0..=1.0).contains(&s.weight) {
                    return Err(Error::config(format!(
                        "symmetry weight must lie in [0, 1], got {}",
                        s.weight
                    )));
                }
                let len = s.normal.iter().map(|v| v * v).sum::<f64>().sqrt();
                if !(len.is_finite() && len > 0.0) {
                    return Err(Error::config(format!(
                        "symmetry normal {:?} has no direction",
                        s.normal
                    )));
                }
                let normal = s.normal.map(|v| v / len);
                let sym = Kernel::Symmetric {
                    normal,
                    offset: s.offset / len,
                    inner: Box::new(k.clone()),
                };
                match s.weight {
                    1.0 => sym,
                    0.0 => k,
                    w => w * sym + (1.0 - w) * k,
                }
            }
        };
        k.validate()?;
        Ok(k)
    }

    fn region(&self, names: &[String], landmarks: Option<&[Landmark]>) -> Result<Region> {
        let Some(lms) = landmarks else {
            return Err(Error::config(format!(
                "regions {names:?} need reference landmarks (--landmarks)"
            )));
        };
        let mut balls = Vec::new();
        for name in names {
            let Some(rule) = self.regions.iter().find(|r| &r.name == name) else {
                return Err(Error::config(format!(
                    "unknown region '{name}' (define it with [[region]])"
                )));
            };
            if rule.landmarks.is_empty() {
                return Err(Error::config(format!(
                    "region '{name}' lists no landmarks: it is empty, so a term restricted to it \
                     would have no variance"
                )));
            }
            if !(rule.radius.is_finite() && rule.radius >= 0.0) {
                return Err(Error::config(format!(
                    "region '{name}': radius must be non-negative"
                )));
            }
            for id in &rule.landmarks {
                let Some(l) = crate::landmarks::find(lms, id) else {
                    return Err(Error::config(format!(
                        "region '{name}' needs landmark '{id}', which the reference landmarks lack"
                    )));
                };
                balls.push((l.point, rule.radius));
            }
        }
        if !(self.region_falloff.is_finite() && self.region_falloff > 0.0) {
            return Err(Error::config("region_falloff must be positive"));
        }
        Ok(Region {
            name: names.join("+"),
            balls,
            falloff: self.region_falloff,
        })
    }
}

impl Term {
    fn regions(&self) -> &[String] {
        match self {
            Term::Gaussian { regions, .. } | Term::Bspline { regions, .. } => regions,
        }
    }
}
