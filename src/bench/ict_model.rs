//! How well a shape model built from registrations of ICT FaceKit faces recovers the FaceKit's
//! own identity space (issue 11's end-to-end check): both subspaces expressed on the reference's
//! vertices, compared by principal angles, with their variance spectra.
//!
//! The correspondence comes from one registration of a whole (unholed) ICT target: each reference
//! vertex lies on the target surface at a point of an ICT triangle, where the FaceKit's identity
//! modes are interpolated. Reference vertices that land farther than 1 mm from the target or on
//! its border (the reference covers more than the FaceKit's face area) are left out. The modes
//! are rotated into the model's frame by the rigid fit of that registration onto the model mean.

use crate::closest_point::SurfaceIndex;
use crate::datasets::ict::FaceKit;
use crate::error::{Error, Result};
use crate::gp::LowRankGp;
use crate::mesh::TriangleMesh;
use crate::model::pca;
use crate::similarity::rigid;
use faer::Mat;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use serde::Serialize;
use std::path::Path;

#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    /// Reference vertices both subspaces are compared on.
    pub vertices: usize,
    /// Principal angles (degrees, increasing) between the leading `k` directions of each.
    pub angles: Vec<f64>,
    /// The same for a PCA of as many FaceKit faces as the model has training faces (rank + 1),
    /// drawn with perfect correspondence: what the sample count alone allows.
    pub sampling_only_angles: Vec<f64>,
    /// Variance spectra on those vertices (mm², decreasing): the FaceKit's and the model's.
    pub ict_variance: Vec<f64>,
    pub model_variance: Vec<f64>,
}

/// `registration`: the model's registration of `target` (an unholed ICT target, whose vertices
/// are the FaceKit's cropped face in order), in the target's frame.
impl Comparison {
    /// What `bench ict-model` prints: the angles beside the sampling-only baseline of `training`
    /// faces, and the leading `components` variances of both.
    pub fn lines(&self, training: usize, components: usize) -> Vec<String> {
        let f = |v: &[f64], n: usize| {
            v.iter()
                .take(n)
                .map(|x| format!("{x:.3}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        vec![
            format!(
                "ict-model: compared on {} reference vertices",
                self.vertices
            ),
            format!(
                "  principal angles (deg): {}",
                f(&self.angles, self.angles.len())
            ),
            format!(
                "  the same from {training} FaceKit faces with perfect correspondence: {}",
                f(&self.sampling_only_angles, self.angles.len())
            ),
            format!(
                "  FaceKit variances (mm2): {}",
                f(&self.ict_variance, components)
            ),
            format!(
                "  built variances   (mm2): {}",
                f(&self.model_variance, components)
            ),
        ]
    }
}

pub fn compare(
    kit: &FaceKit,
    model: &LowRankGp,
    registration: &TriangleMesh,
    target: &TriangleMesh,
    k: usize,
) -> Result<Comparison> {
    if target.positions.len() != kit.neutral.positions.len() {
        return Err(Error::msg(format!(
            "the target has {} vertices, the FaceKit face {}: use a target without a hole",
            target.positions.len(),
            kit.neutral.positions.len()
        )));
    }
    if registration.positions.len() != model.n_points() {
        return Err(Error::msg(format!(
            "the registration has {} vertices, the model {}",
            registration.positions.len(),
            model.n_points()
        )));
    }
    let index = SurfaceIndex::new(target)?;
    let kept: Vec<(usize, crate::closest_point::Closest)> = registration
        .positions
        .iter()
        .enumerate()
        .map(|(v, &p)| (v, index.closest(p)))
        .filter(|(_, c)| c.distance < 1.0 && !c.on_boundary)
        .collect();
    if kept.len() < 10 {
        return Err(Error::msg(
            "fewer than 10 reference vertices lie on the target: is this its registration?",
        ));
    }
    let mean: Vec<[f64; 3]> = (0..model.n_points())
        .map(|v| {
            let p = model.reference.positions[v];
            [0, 1, 2].map(|a| p[a] + model.mean[3 * v + a])
        })
        .collect();
    let from: Vec<[f64; 3]> = kept
        .iter()
        .map(|(v, _)| registration.positions[*v])
        .collect();
    let to: Vec<[f64; 3]> = kept.iter().map(|(v, _)| mean[*v]).collect();
    let (r, _, _) = rigid(&from, &to)?;
    let rows = 3 * kept.len();
    let mut ict = Mat::<f64>::zeros(rows, kit.identity.len());
    for (j, mode) in kit.identity.iter().enumerate() {
        for (i, (_, c)) in kept.iter().enumerate() {
            let tri = target.triangles[c.triangle as usize];
            let mut d = [0.0; 3];
            for (corner, &vtx) in tri.iter().enumerate() {
                for a in 0..3 {
                    d[a] += c.bary[corner] * mode[vtx as usize][a];
                }
            }
            for a in 0..3 {
                ict[(3 * i + a, j)] = (0..3).map(|b| r[a][b] * d[b]).sum();
            }
        }
    }
    let mut ours = Mat::<f64>::zeros(rows, model.rank());
    for c in 0..model.rank() {
        let s = model.variance[c].max(0.0).sqrt();
        let col = &model.basis[c * model.dim()..(c + 1) * model.dim()];
        for (i, (v, _)) in kept.iter().enumerate() {
            for a in 0..3 {
                ours[(3 * i + a, c)] = s * col[3 * v + a] as f64;
            }
        }
    }
    let (u_ict, s_ict) = principal(&ict)?;
    let (u_ours, s_ours) = principal(&ours)?;
    let k = k.min(u_ict.ncols()).min(u_ours.ncols());
    let angles = pca::angles(u_ours.as_ref(), u_ict.as_ref(), k);
    // Sampling only: n faces a·z, centred, their principal directions.
    let n = model.rank() + 1;
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let z = Mat::<f64>::from_fn(kit.identity.len(), n, |_, _| rng.sample(StandardNormal));
    let mut x = &ict * &z;
    for r in 0..x.nrows() {
        let m = (0..n).map(|j| x[(r, j)]).sum::<f64>() / n as f64;
        for j in 0..n {
            x[(r, j)] -= m;
        }
    }
    let (u_sampled, _) = principal(&x)?;
    let sampling_only_angles = pca::angles(u_sampled.as_ref(), u_ict.as_ref(), k);
    Ok(Comparison {
        vertices: kept.len(),
        angles,
        sampling_only_angles,
        ict_variance: s_ict,
        model_variance: s_ours,
    })
}

/// Left singular vectors and squared singular values (decreasing) of `a`: the principal
/// directions and variances of the Gaussian a·z, z ~ N(0, I).
fn principal(a: &Mat<f64>) -> Result<(Mat<f64>, Vec<f64>)> {
    let svd = a
        .thin_svd()
        .map_err(|e| Error::msg(format!("SVD failed: {e:?}")))?;
    let s = svd.S().column_vector();
    let mut order: Vec<usize> = (0..s.nrows()).collect();
    order.sort_by(|&x, &y| s[y].total_cmp(&s[x]));
    let u = svd.U();
    let mut out = Mat::<f64>::zeros(a.nrows(), order.len());
    for (c, &k) in order.iter().enumerate() {
        for r in 0..a.nrows() {
            out[(r, c)] = u[(r, k)];
        }
    }
    Ok((out, order.iter().map(|&k| s[k] * s[k]).collect()))
}

/// `compare` from files: the FaceKit folder (cropped to `face_vertices`), the model, an unholed
/// target and its registration. Also returns the training-face count the sampling-only angles
/// used.
pub fn run(
    facekit: &Path,
    face_vertices: usize,
    model: &Path,
    target: &Path,
    registration: &Path,
    k: usize,
) -> Result<(Comparison, usize)> {
    let kit = crate::datasets::ict::load(facekit, face_vertices)?;
    let (gp, _) = crate::gp::file::read_gp(model)?;
    let t = TriangleMesh::read(target)?;
    let r = TriangleMesh::read(registration)?;
    let c = compare(&kit, &gp, &r, &t, k).map_err(|e| e.in_file(model))?;
    Ok((c, gp.rank() + 1))
}

/// What `bench ict-model` compares and where it writes.
#[derive(clap::Args, Clone, Debug)]
pub struct Setup {
    #[arg(long)]
    pub facekit: std::path::PathBuf,
    /// Crop to FaceKit vertices 0..N, as ict-targets did.
    #[arg(long, default_value_t = crate::datasets::ict::FACE_VERTICES, value_parser = crate::flags::count(100, 1_000_000))]
    pub face_vertices: usize,
    /// The built model (.h5).
    #[arg(long)]
    pub model: std::path::PathBuf,
    /// An unholed ICT target (.ply) and the model's registration of it.
    #[arg(long)]
    pub target: std::path::PathBuf,
    #[arg(long)]
    pub registration: std::path::PathBuf,
    /// Leading components compared (1–1000).
    #[arg(long, default_value_t = 20, value_parser = crate::flags::count(1, 1000))]
    pub components: usize,
    /// Output folder (ict-model.json, ict-model.png).
    #[arg(short, long, value_parser = crate::flags::output_folder)]
    pub output: std::path::PathBuf,
}

/// `bench ict-model`: [`run`], written to `s.output`, its table printed.
pub fn report(s: &Setup, print: &mut dyn FnMut(String)) -> Result<()> {
    let k = s.components;
    let (c, training) = run(
        &s.facekit,
        s.face_vertices,
        &s.model,
        &s.target,
        &s.registration,
        k,
    )?;
    c.write(&s.output)?;
    for l in c.lines(training, k) {
        print(l);
    }
    print(format!(
        "ict-model: wrote {}/ict-model.{{json,png}}",
        s.output.display()
    ));
    Ok(())
}

impl Comparison {
    /// `dir/ict-model.json` and `dir/ict-model.png`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, e))?;
        self.write_png(&dir.join("ict-model.png"))?;
        let json = serde_json::to_string_pretty(self).map_err(|e| Error::msg(e.to_string()))?;
        crate::output::write_atomic(&dir.join("ict-model.json"), |p| {
            std::fs::write(p, &json).map_err(|e| Error::file(p, e))
        })
    }

    /// The two variance spectra on a log scale, and the principal angles.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        use crate::render::plot::{write_png, Panel, Series, PALETTE};
        let spectrum = |v: &[f64], label: &str, c: usize| Series {
            label: label.into(),
            points: v
                .iter()
                .enumerate()
                .map(|(i, &x)| ((i + 1) as f64, x))
                .collect(),
            color: PALETTE[c],
        };
        write_png(
            path,
            &[
                Panel {
                    title: "variance mm2".into(),
                    x_label: "component".into(),
                    series: vec![
                        spectrum(&self.ict_variance, "ict", 0),
                        spectrum(&self.model_variance, "built", 1),
                    ],
                    log_y: true,
                },
                Panel {
                    title: "principal angles deg".into(),
                    x_label: "angle".into(),
                    series: vec![
                        spectrum(&self.angles, "built", 1),
                        spectrum(&self.sampling_only_angles, "sampling only", 2),
                    ],
                    log_y: false,
                },
            ],
        )
    }
}
