//! Smooth region indicators for spatially varying kernels (paper eq. 13).
//!
//! A region is a union of balls; its indicator is w(x) = exp(−d²/ρ²) with d the distance from x to the
//! region (0 inside). Balls keep the indicator a function of position, so it can be evaluated at a
//! mirrored point ȳ that is no vertex, which the symmetric kernel needs.

#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    pub name: String,
    pub balls: Vec<([f64; 3], f64)>,
    /// Fall-off length ρ of the indicator outside the region (mm).
    pub falloff: f64,
}

impl Region {
    /// Distance from `p` to the union of balls, 0 inside.
    pub fn distance(&self, p: [f64; 3]) -> f64 {
        self.balls
            .iter()
            .map(|(c, r)| {
                let d =
                    ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
                (d - r).max(0.0)
            })
            .fold(f64::INFINITY, f64::min)
    }

    pub fn weight(&self, p: [f64; 3]) -> f64 {
        if self.balls.is_empty() {
            return 0.0;
        }
        let d = self.distance(p);
        (-(d * d) / (self.falloff * self.falloff)).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weight_is_one_inside_and_decays_outside() {
        let r = Region {
            name: "eye".into(),
            balls: vec![([0.0, 0.0, 0.0], 10.0)],
            falloff: 40.0,
        };
        assert_eq!(r.weight([5.0, 0.0, 0.0]), 1.0);
        let w = r.weight([50.0, 0.0, 0.0]);
        assert!((w - (-1.0f64).exp()).abs() < 1e-15);
    }
}
