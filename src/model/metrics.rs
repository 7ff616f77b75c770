//! The three standard measures of a statistical shape model (Styner et al. 2003), as curves over
//! the number of components k:
//! - compactness: the fraction of the training variance the first k components capture;
//! - generalization: leave-one-out, the mean vertex distance between a training shape and its
//!   best reconstruction by the first k components of the model built without it;
//! - specificity: the mean vertex distance from random samples of the k-component model to their
//!   nearest training shape.
//!
//! Leave-one-out needs n models of n − 1 shapes: each comes from the one n × n Gram matrix of
//! the (aligned) data, centred for its subset, so no model is rebuilt from the data. Distances
//! are measured on a fixed random subset of vertices (`max_vertices`), which estimates the mean
//! over all vertices without bias and keeps 200 × 53k-vertex sets to seconds per curve.

use super::pca::{self, pca, Noise};
use crate::error::{Error, Result};
use faer::{Mat, Side};
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use serde::Serialize;
use std::io::Write as _;
use std::path::Path;

#[derive(Clone, Copy, Debug, clap::Args)]
// Its own group id: `eval model` flattens it beside `model::build::Options`.
#[group(id = "metrics")]
pub struct Options {
    /// Curves up to this many components (capped at n − 2, what leave-one-out models have).
    #[arg(long, default_value_t = 50, value_parser = crate::flags::count(1, 1000))]
    pub max_components: usize,
    /// Random samples per point of the specificity curve (1–100000).
    #[arg(long, default_value_t = 100, value_parser = crate::flags::count(1, 100_000))]
    pub samples: usize,
    /// Vertices the distances are measured on (a fixed random subset; 0: all).
    #[arg(long, default_value_t = 5000, value_parser = crate::flags::zero_or(10, 100_000_000))]
    pub max_vertices: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_components: 50,
            samples: 100,
            max_vertices: 5000,
            seed: 1,
        }
    }
}

/// Mean and standard deviation over the training shapes (generalization) or the random
/// samples (specificity), mm.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Spread {
    pub mean: f64,
    pub sd: f64,
}

impl Spread {
    fn of(v: &[f64]) -> Self {
        let n = v.len().max(1) as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
        Spread {
            mean,
            sd: var.sqrt(),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Curves {
    pub shapes: usize,
    pub vertices_measured: usize,
    /// k = 1, 2, …
    pub components: Vec<usize>,
    pub compactness: Vec<f64>,
    pub generalization: Vec<Spread>,
    pub specificity: Vec<Spread>,
}

/// The curves of the model PCA builds from `data` (3N × n, aligned shapes as columns).
pub fn curves(data: &Mat<f64>, o: &Options) -> Result<Curves> {
    let (d, n) = (data.nrows(), data.ncols());
    if n < 3 {
        return Err(Error::msg(format!(
            "model metrics need at least 3 shapes (leave-one-out of 2 leaves 1), got {n}"
        )));
    }
    let kmax = o.max_components.min(n - 2).max(1);
    let nv = d / 3;
    let mut rng = rand::rngs::StdRng::seed_from_u64(o.seed);
    let verts: Vec<usize> = if o.max_vertices == 0 || o.max_vertices >= nv {
        (0..nv).collect()
    } else {
        let mut v = rand::seq::index::sample(&mut rng, nv, o.max_vertices).into_vec();
        v.sort_unstable();
        v
    };
    let rows: Vec<usize> = verts
        .iter()
        .flat_map(|&v| [3 * v, 3 * v + 1, 3 * v + 2])
        .collect();
    let mut xr = Mat::<f64>::zeros(rows.len(), n);
    for j in 0..n {
        let c = data.col_as_slice(j);
        for (dst, &r) in xr.col_as_slice_mut(j).iter_mut().zip(&rows) {
            *dst = c[r];
        }
    }
    let k_full = data.transpose() * data;

    let (model, report) = pca(
        data.clone(),
        &pca::Options {
            max_rank: kmax,
            variance: 1.0,
            noise: Noise::Fixed(0.0),
        },
    )?;
    let mut acc = 0.0;
    let compactness: Vec<f64> = report
        .eigenvalues
        .iter()
        .take(kmax)
        .map(|l| {
            acc += l;
            acc / report.total_variance
        })
        .collect();

    let generalization = leave_one_out(&k_full, &xr, kmax);

    // Specificity: one set of coefficient vectors, truncated to k, so the curve is smooth in k.
    let alphas: Vec<Vec<f64>> = (0..o.samples.max(1))
        .map(|_| (0..kmax).map(|_| rng.sample(StandardNormal)).collect())
        .collect();
    let mut basis_r = Mat::<f64>::zeros(rows.len(), model.rank());
    for k in 0..model.rank() {
        let s = model.variance[k].sqrt();
        let col = model.column(k);
        for (dst, &r) in basis_r.col_as_slice_mut(k).iter_mut().zip(&rows) {
            *dst = col[r] as f64 * s;
        }
    }
    let mean_r: Vec<f64> = rows.iter().map(|&r| model.mean[r]).collect();
    let specificity: Vec<Spread> = (1..=kmax.min(model.rank()))
        .map(|k| {
            let per_sample: Vec<f64> = alphas
                .iter()
                .map(|a| {
                    let mut x = mean_r.clone();
                    for (c, &ac) in a.iter().enumerate().take(k) {
                        for (xi, b) in x.iter_mut().zip(basis_r.col_as_slice(c)) {
                            *xi += ac * b;
                        }
                    }
                    (0..n)
                        .map(|j| mean_vertex_distance(&x, xr.col_as_slice(j)))
                        .fold(f64::INFINITY, f64::min)
                })
                .collect();
            Spread::of(&per_sample)
        })
        .collect();
    let k = compactness
        .len()
        .min(generalization.len())
        .min(specificity.len());
    Ok(Curves {
        shapes: n,
        vertices_measured: verts.len(),
        components: (1..=k).collect(),
        compactness: compactness[..k].to_vec(),
        generalization: generalization[..k].to_vec(),
        specificity: specificity[..k].to_vec(),
    })
}

fn mean_vertex_distance(a: &[f64], b: &[f64]) -> f64 {
    let m = a.len() / 3;
    a.chunks_exact(3)
        .zip(b.chunks_exact(3))
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .sum::<f64>()
        / m.max(1) as f64
}

/// Generalization for k = 1..=kmax from the full Gram matrix K = XᵀX and the measured rows X_R.
fn leave_one_out(k_full: &Mat<f64>, xr: &Mat<f64>, kmax: usize) -> Vec<Spread> {
    let n = k_full.nrows();
    let m = n - 1;
    let mut per_k: Vec<Vec<f64>> = vec![Vec::with_capacity(n); kmax];
    for i in 0..n {
        let s: Vec<usize> = (0..n).filter(|&j| j != i).collect();
        // Centred Gram of the subset: G = K_SS − 1·k̄ᵀ − k̄·1ᵀ + k̿.
        let kbar: Vec<f64> = s
            .iter()
            .map(|&a| s.iter().map(|&b| k_full[(a, b)]).sum::<f64>() / m as f64)
            .collect();
        let kbb = kbar.iter().sum::<f64>() / m as f64;
        let mut g = Mat::<f64>::zeros(m, m);
        for (p, &a) in s.iter().enumerate() {
            for (q, &b) in s.iter().enumerate() {
                g[(p, q)] = k_full[(a, b)] - kbar[p] - kbar[q] + kbb;
            }
        }
        // Yᵀe with e = x_i − mean: (x_a − x̄)ᵀ(x_i − x̄), x̄ the subset's mean.
        let ki_bar = s.iter().map(|&b| k_full[(i, b)]).sum::<f64>() / m as f64;
        let yte: Vec<f64> = s
            .iter()
            .enumerate()
            .map(|(p, &a)| k_full[(a, i)] - kbar[p] - ki_bar + kbb)
            .collect();
        let Ok(evd) = g.self_adjoint_eigen(Side::Lower) else {
            continue;
        };
        let mut order: Vec<usize> = (0..m).collect();
        let sv = evd.S().column_vector();
        order.sort_by(|&a, &b| sv[b].total_cmp(&sv[a]));
        let v = evd.U();
        // Measured rows of the subset's centred data, and of e.
        let mut yr = Mat::<f64>::zeros(xr.nrows(), m);
        let mut mean_r = vec![0.0; xr.nrows()];
        for &a in &s {
            for (mr, x) in mean_r.iter_mut().zip(xr.col_as_slice(a)) {
                *mr += x / m as f64;
            }
        }
        for (p, &a) in s.iter().enumerate() {
            for ((y, x), mr) in yr
                .col_as_slice_mut(p)
                .iter_mut()
                .zip(xr.col_as_slice(a))
                .zip(&mean_r)
            {
                *y = x - mr;
            }
        }
        let mut resid: Vec<f64> = xr
            .col_as_slice(i)
            .iter()
            .zip(&mean_r)
            .map(|(x, mr)| x - mr)
            .collect();
        // u_k = Y v_k / √μ_k and c_k = u_kᵀe = v_kᵀ(Yᵀe)/√μ_k, so c_k u_k = Y v_k (v_kᵀYᵀe)/μ_k.
        for (k, &col) in order.iter().take(kmax).enumerate() {
            let mu = sv[col];
            if mu > 1e-12 * sv[order[0]] {
                let vk: Vec<f64> = (0..m).map(|p| v[(p, col)]).collect();
                let w = vk.iter().zip(&yte).map(|(a, b)| a * b).sum::<f64>() / mu;
                for (p, &vp) in vk.iter().enumerate() {
                    let f = w * vp;
                    if f != 0.0 {
                        for (r, y) in resid.iter_mut().zip(yr.col_as_slice(p)) {
                            *r -= f * y;
                        }
                    }
                }
            }
            let err = resid
                .chunks_exact(3)
                .map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt())
                .sum::<f64>()
                / (resid.len() / 3).max(1) as f64;
            per_k[k].push(err);
        }
    }
    per_k
        .iter()
        .filter(|v| !v.is_empty())
        .map(|v| Spread::of(v))
        .collect()
}

/// The curves of the shape model `build-model` would build with `build` (its training data read
/// and aligned the same way).
pub fn evaluate(
    build: &super::build::Options,
    o: &Options,
    progress: &dyn super::build::Progress,
) -> Result<Curves> {
    let t = super::build::training_data(build, progress)?;
    progress.step("metrics");
    curves(&t.neutral, o).map_err(|e| e.in_file(&build.registrations))
}

/// `eval model`: [`evaluate`] written to the folder `output` (refused where it holds an input or
/// is not facemorph's to write).
pub fn write_folder(
    build: &super::build::Options,
    o: &Options,
    output: &Path,
    progress: &dyn super::build::Progress,
) -> Result<Curves> {
    build.check_output("-o", output)?;
    crate::output::check_folder(output)?;
    let c = evaluate(build, o, progress)?;
    c.write(output)?;
    Ok(c)
}

impl Curves {
    /// The curves as a table (`eval model`).
    pub fn lines(&self) -> Vec<String> {
        let mut out = vec![format!(
            "{:>10} {:>12} {:>16} {:>16}",
            "components", "compactness", "generalization", "specificity"
        )];
        for i in 0..self.components.len() {
            out.push(format!(
                "{:>10} {:>12.4} {:>10.3} ±{:>5.3} {:>10.3} ±{:>5.3}",
                self.components[i],
                self.compactness[i],
                self.generalization[i].mean,
                self.generalization[i].sd,
                self.specificity[i].mean,
                self.specificity[i].sd
            ));
        }
        out
    }

    /// `dir/metrics.csv`, `metrics.json` and `metrics.png`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        crate::output::claim_folder(dir, "model-metrics")?;
        for f in ["metrics.csv", "metrics.png", "metrics.json"] {
            crate::output::not_a_link(&dir.join(f))?;
        }
        self.write_csv(&dir.join("metrics.csv"))?;
        self.write_png(&dir.join("metrics.png"))?;
        let json = serde_json::to_string_pretty(self).map_err(|e| Error::msg(e.to_string()))?;
        crate::output::write_atomic(&dir.join("metrics.json"), |t| {
            std::fs::write(t, &json).map_err(|e| Error::file(t, e))
        })
    }

    /// The three curves side by side.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        use crate::render::plot::{write_png, Panel, Series, PALETTE};
        let k: Vec<f64> = self.components.iter().map(|&k| k as f64).collect();
        let series = |label: &str, y: Vec<f64>, c: usize| Series {
            label: label.into(),
            points: k.iter().copied().zip(y).collect(),
            color: PALETTE[c],
        };
        let panel = |title: &str, s: Series| Panel {
            title: title.into(),
            x_label: "components".into(),
            series: vec![s],
            log_y: false,
        };
        write_png(
            path,
            &[
                panel("compactness", series("", self.compactness.clone(), 0)),
                panel(
                    "generalization mm",
                    series("", self.generalization.iter().map(|s| s.mean).collect(), 1),
                ),
                panel(
                    "specificity mm",
                    series("", self.specificity.iter().map(|s| s.mean).collect(), 2),
                ),
            ],
        )
    }

    /// `k,compactness,generalization_mean,generalization_sd,specificity_mean,specificity_sd`.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        crate::output::write_atomic(path, |tmp| {
            let mut f = std::fs::File::create(tmp).map_err(|e| Error::file(tmp, e))?;
            let mut s = String::from(
                "components,compactness,generalization_mm,generalization_sd_mm,specificity_mm,specificity_sd_mm\n",
            );
            for i in 0..self.components.len() {
                let (g, sp) = (self.generalization[i], self.specificity[i]);
                s += &format!(
                    "{},{:.6},{:.6},{:.6},{:.6},{:.6}\n",
                    self.components[i], self.compactness[i], g.mean, g.sd, sp.mean, sp.sd
                );
            }
            f.write_all(s.as_bytes()).map_err(|e| Error::file(tmp, e))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force leave-one-out: rebuild the model without shape i by PCA and reconstruct it.
    fn brute(data: &Mat<f64>, k: usize) -> f64 {
        let n = data.ncols();
        let mut errs = Vec::new();
        for i in 0..n {
            let mut rest = Mat::<f64>::zeros(data.nrows(), n - 1);
            for (p, j) in (0..n).filter(|&j| j != i).enumerate() {
                rest.col_as_slice_mut(p)
                    .copy_from_slice(data.col_as_slice(j));
            }
            let (m, _) = pca(
                rest,
                &pca::Options {
                    max_rank: k,
                    variance: 1.0,
                    noise: Noise::Fixed(0.0),
                },
            )
            .unwrap();
            let alpha = m.project(data.col_as_slice(i));
            let rec = m.instance(&alpha);
            errs.push(mean_vertex_distance(&rec, data.col_as_slice(i)));
        }
        errs.iter().sum::<f64>() / n as f64
    }

    #[test]
    fn leave_one_out_from_the_gram_matrix_matches_rebuilding_each_model() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let (d, n) = (90, 12);
        let mut data = Mat::<f64>::zeros(d, n);
        for j in 0..n {
            // A few strong directions plus noise, so the curves fall and then flatten.
            let a: [f64; 3] = [
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
                rng.sample(StandardNormal),
            ];
            for r in 0..d {
                let x = r as f64;
                data[(r, j)] = 5.0 * a[0] * (x * 0.1).sin()
                    + 3.0 * a[1] * (x * 0.23).cos()
                    + a[2] * (x * 0.05)
                    + 0.2 * rng.sample::<f64, _>(StandardNormal);
            }
        }
        let c = curves(
            &data,
            &Options {
                max_components: 5,
                samples: 20,
                max_vertices: 0,
                seed: 1,
            },
        )
        .unwrap();
        assert_eq!(c.components, vec![1, 2, 3, 4, 5]);
        for k in 1..=5 {
            let b = brute(&data, k);
            let g = c.generalization[k - 1].mean;
            // The brute force goes through the f32 basis a model stores.
            assert!((g - b).abs() < 1e-6 * b, "k = {k}: {g} vs brute force {b}");
        }
        // Compactness rises to 1; generalization falls; the 3-component model explains almost
        // all of the data, so its samples are close to training shapes.
        assert!(c.compactness.windows(2).all(|w| w[1] >= w[0]) && c.compactness[4] <= 1.0);
        assert!(c.generalization[2].mean < 0.5 * c.generalization[0].mean);
        assert!(c
            .specificity
            .iter()
            .all(|s| s.mean.is_finite() && s.mean > 0.0));
    }
}
