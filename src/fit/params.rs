//! The state a fit samples: the scene (camera, pose, light, colour transform) and the model's
//! shape, expression and colour coefficients.

use crate::render::scene::Scene;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Parameters {
    pub scene: Scene,
    pub shape: Vec<f64>,
    pub expression: Vec<f64>,
    pub color: Vec<f64>,
}

impl Parameters {
    /// Everything a chain moves, as one vector: shape, expression, colour, light (9 × rgb),
    /// yaw, pitch, roll, translation, focal length, colour transform (gain, contrast, offset).
    pub fn to_vector(&self) -> Vec<f64> {
        let s = &self.scene;
        let mut x = self.shape.clone();
        x.extend(&self.expression);
        x.extend(&self.color);
        x.extend(s.light.coefficients.iter().flatten());
        x.extend([s.pose.yaw, s.pose.pitch, s.pose.roll]);
        x.extend(s.pose.translation);
        x.push(s.camera.focal_length);
        x.extend(s.color_transform.gain);
        x.push(s.color_transform.contrast);
        x.extend(s.color_transform.offset);
        x
    }

    /// These parameters with what `to_vector` lists replaced by `x`.
    pub fn with_vector(&self, x: &[f64]) -> Parameters {
        let (ns, ne, nc) = (self.shape.len(), self.expression.len(), self.color.len());
        let mut q = self.clone();
        q.shape = x[..ns].to_vec();
        q.expression = x[ns..ns + ne].to_vec();
        q.color = x[ns + ne..ns + ne + nc].to_vec();
        let r = &x[ns + ne + nc..];
        let s = &mut q.scene;
        for (j, l) in s.light.coefficients.iter_mut().enumerate() {
            *l = std::array::from_fn(|ch| r[3 * j + ch]);
        }
        (s.pose.yaw, s.pose.pitch, s.pose.roll) = (r[27], r[28], r[29]);
        s.pose.translation = [r[30], r[31], r[32]];
        s.camera.focal_length = r[33];
        s.color_transform.gain = [r[34], r[35], r[36]];
        s.color_transform.contrast = r[37];
        s.color_transform.offset = [r[38], r[39], r[40]];
        q
    }

    pub fn mean(scene: Scene, shape: usize, expression: usize, color: usize) -> Self {
        Parameters {
            scene,
            shape: vec![0.0; shape],
            expression: vec![0.0; expression],
            color: vec![0.0; color],
        }
    }
}

/// The mean of the states a chain visits, each step counted (a rejected step counts its state
/// again), as Monte-Carlo averages of a Markov chain do.
#[derive(Clone, Debug, Default)]
pub struct Mean {
    sum: Vec<f64>,
    count: usize,
}

impl Mean {
    pub fn add(&mut self, p: &Parameters) {
        let x = p.to_vector();
        if self.sum.is_empty() {
            self.sum = vec![0.0; x.len()];
        }
        for (a, b) in self.sum.iter_mut().zip(x) {
            *a += b;
        }
        self.count += 1;
    }

    pub fn count(&self) -> usize {
        self.count
    }

    /// The mean, with `like`'s fixed parts (camera geometry, ranks); None before any state.
    pub fn get(&self, like: &Parameters) -> Option<Parameters> {
        (self.count > 0).then(|| {
            let n = self.count as f64;
            like.with_vector(&self.sum.iter().map(|v| v / n).collect::<Vec<_>>())
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vector_round_trips_and_the_mean_averages_every_part() {
        let mut a = Parameters::mean(Scene::new(64, 48), 3, 2, 4);
        a.shape = vec![1.0, -2.0, 0.5];
        a.expression = vec![0.25, 3.0];
        a.color = vec![0.1, 0.2, 0.3, 0.4];
        a.scene.light.coefficients[4] = [0.5, 0.6, 0.7];
        a.scene.pose.yaw = 0.3;
        a.scene.pose.translation = [1.0, 2.0, -900.0];
        a.scene.camera.focal_length *= 1.5;
        a.scene.color_transform.contrast = 0.8;
        a.scene.color_transform.offset = [0.01, 0.02, 0.03];
        assert_eq!(a.with_vector(&a.to_vector()), a);
        let b = Parameters::mean(a.scene, 3, 2, 4).with_vector(&vec![2.0; a.to_vector().len()]);
        let mut m = Mean::default();
        assert!(m.get(&a).is_none());
        for p in [&a, &b, &b] {
            m.add(p);
        }
        let want: Vec<f64> = a.to_vector().iter().map(|x| (x + 4.0) / 3.0).collect();
        let got = m.get(&a).unwrap();
        assert_eq!(m.count(), 3);
        for (g, w) in got.to_vector().iter().zip(&want) {
            assert!((g - w).abs() < 1e-12, "{g} vs {w}");
        }
        assert_eq!(got.scene.camera.width, 64);
    }
}
