//! Algorithm 1 of the paper: similarity alignment from landmarks, the landmark posterior, then a
//! schedule of L-BFGS levels with decreasing regularisation, outlier and hole rejection, and
//! line-landmark posteriors recomputed before every level.

use super::borders::Borders;
use super::landmark_term::LandmarkTerm;
use super::lbfgs;
use super::lines::{closest_on_polyline, Lines};
use super::objective::{evaluate, ModelPoints, Reverse};
use super::precondition::Preconditioner;
use super::schedule::{default_levels, gauss_newton_levels, ibug_landmark_noise, Level};
use crate::closest_point::gpu::ClosestPointGpu;
use crate::closest_point::{ClosestPoints, SurfaceIndex};
use crate::error::{Error, Result};
use crate::gp::posterior::{isotropic, CoefficientPosterior, Observation};
use crate::gp::LowRankGp;
use crate::kernel::M3;
use crate::landmarks::Landmark;
use crate::mesh::TriangleMesh;
use crate::similarity::{apply, invert, rigid, similarity, transform_covariance, Similarity};
use crate::stats::percentile;
use rand::seq::index::sample;
use rand::SeedableRng;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// How the target is brought into the reference frame from the landmarks before the GP fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Align {
    /// Least-squares similarity (rotation, translation, scale): the paper's choice.
    Similarity,
    /// Rotation and translation only: the target's size is left to the model.
    Rigid,
    /// None: the target is already in the reference frame.
    None,
}

#[derive(Clone, Debug)]
pub struct Options {
    pub align: Align,
    pub levels: Vec<Level>,
    /// Landmark noise variance (mm²) by landmark id; iBUG defaults (3 mm² for brows and eyelids).
    pub landmark_noise: fn(&str) -> f64,
    /// Noise (mm²) of line-landmark observations.
    pub line_noise: f64,
    /// Drop model points whose closest target point lies on the target's border, or within this
    /// distance (mm) of a hole (the paper's code uses 8 mm, at the outer rim too: that leaves the
    /// reference's own border band without data, and the registration shrinks from it; see
    /// `borders`).
    pub hole_distance: f64,
    /// Reference landmark ids around which hole rejection is off where the target's nearest
    /// border is its open mouth (`borders::Borders`: the loop the target's landmarks of these
    /// ids lie on).
    pub hole_exempt_landmarks: Vec<String>,
    pub hole_exempt_radius: f64,
    /// At most this many model points in the data term (a fixed random subset; all if fewer).
    pub max_points: usize,
    pub huber_k: f64,
    pub seed: u64,
    /// Add the target → model term (every model vertex becomes a model point; the forward term
    /// still uses at most `max_points` of them). It keeps the border band out to the target's
    /// border on clean targets (known-truth benchmark, Gaussian prior, both with hole distance
    /// 0: 0.47 mm against 0.50 forward-only, 0.51 against 0.56 with holes), but real scans have
    /// surface inside the face the reference does not model (eyeballs behind the lids, the
    /// mouth's inside) and it pulls the model onto that (james: 0.36 mm surface distance against
    /// 0.24, measured with memory 30 carried across levels), at twice the time at 53k vertices;
    /// so it is asked for, not the default.
    pub symmetric: bool,
    /// Run each level's L-BFGS on Gauss–Newton-preconditioned coefficients
    /// (`precondition::Preconditioner`), so that the levels converge along the directions that
    /// slide the model over the target; with `schedule::gauss_newton_levels`.
    pub gauss_newton: bool,
    /// The landmarks' weight against the surface term never falls below this
    /// (`landmark_term`); 0: the paper's, η at every level.
    pub landmark_floor: f64,
}

impl Default for Options {
    /// The paper's Algorithm 1: plain L-BFGS levels (20 iterations) from regularisation 1 to
    /// 1e-6, the landmarks weighed by the regularisation through the landmark posterior.
    fn default() -> Self {
        Options {
            align: Align::Similarity,
            levels: default_levels(),
            landmark_noise: ibug_landmark_noise,
            line_noise: 1.0,
            hole_distance: 8.0,
            hole_exempt_landmarks: (48..68).map(|i| i.to_string()).collect(),
            hole_exempt_radius: 12.0,
            max_points: 20_000,
            huber_k: super::huber::K,
            seed: 0,
            symmetric: false,
            gauss_newton: false,
            landmark_floor: 0.0,
        }
    }
}

/// The floor of the landmarks' weight of `Options::gauss_newton`: the paper's third level. Their
/// term then weighs a 1 mm miss of a landmark of unit variance like a mean surface distance of
/// about 0.04 mm (the mean Huber loss ½d²), so landmarks clearly at odds with the surface still
/// give way.
pub const LANDMARK_FLOOR: f64 = 1e-3;

/// The relative decrease of a level's objective below which its L-BFGS stops. The closest
/// points come from f32 arithmetic on the device, so the objective is not smooth below about
/// 1e-7 relative, and a line search there only chases rounding: with the 1e-10 of
/// `lbfgs::Options` one known-truth registration (face prior, Gauss–Newton levels) took 146
/// evaluations instead of 25, most of them failed line searches, for the same correspondence to
/// 0.001 mm (the paper's levels: the same errors to 0.001 mm).
pub const VALUE_TOLERANCE: f64 = 1e-6;

impl Options {
    /// Gauss–Newton-preconditioned levels down to regularisation 1e-4 (`schedule::FLOOR`), the
    /// landmarks' weight floored at `LANDMARK_FLOOR` (`landmark_term`). On the known-truth
    /// benchmark at 10k vertices (same-extent targets) it beats the paper's levels: Gaussian
    /// prior of rank 300 0.51 → 0.37 mm, face prior 0.64 → 0.59, in half to three quarters of
    /// the time, and the real scans end 0.03–0.1 mm closer to their surface. But it loses where
    /// the prior cannot represent the target (Gaussian prior of rank 150: 0.75 → 0.93 mm), and a
    /// model built from its registrations of 100 ICT faces is further from the FaceKit's own
    /// identity space (mean principal angle 42.9° against 40.5°, generalisation with 20
    /// components 1.49 against 1.36 mm): so it is asked for, not the default.
    pub fn gauss_newton() -> Self {
        Options {
            levels: gauss_newton_levels(),
            gauss_newton: true,
            landmark_floor: LANDMARK_FLOOR,
            ..Default::default()
        }
    }
}

pub struct Input<'a> {
    pub model: &'a LowRankGp,
    pub reference_landmarks: &'a [Landmark],
    pub target: &'a TriangleMesh,
    pub target_landmarks: &'a [Landmark],
    /// Reference lines as vertex chains and the target's lines of the same names.
    pub lines: Option<(&'a BTreeMap<String, Vec<u32>>, &'a Lines)>,
}

#[derive(Clone, Debug, Serialize)]
pub struct LevelReport {
    pub regularization: f64,
    pub outlier_threshold: Option<f64>,
    pub cost: f64,
    pub points_used: usize,
    pub mean_distance: f64,
    pub p95_distance: f64,
    pub iterations: usize,
    /// Objective evaluations (each one a closest-point query of every model point).
    pub evaluations: usize,
    /// ‖∂E/∂β‖ where the level stopped.
    pub gradient_norm: f64,
    pub stop: lbfgs::Stop,
    pub seconds: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub landmarks_used: usize,
    pub align: Align,
    /// The scale of the alignment (1 unless it is a similarity).
    pub similarity_scale: f64,
    pub levels: Vec<LevelReport>,
    pub mean_distance: f64,
    pub p95_distance: f64,
    pub seconds: f64,
    pub backend: String,
}

pub struct Registration {
    /// The reference topology, in the target's coordinates.
    pub mesh: TriangleMesh,
    /// Per-vertex distance to the target surface.
    pub distances: Vec<f64>,
    pub alpha: Vec<f64>,
    /// The similarity from the reference frame to the target's.
    pub to_target: Similarity,
    pub report: Report,
}

/// Reference landmark → (barycentric location on the reference surface, surface point).
fn locate(reference: &TriangleMesh, p: [f64; 3]) -> (Vec<(u32, f64)>, [f64; 3]) {
    let s = reference.locate(p);
    (s.vertices.into_iter().zip(s.weights).collect(), s.point)
}

/// The noise of a target landmark in the reference frame: the file's own covariance carried
/// through the alignment, else the schedule's default for its id.
fn landmark_noise(target: &Landmark, to_ref: &Similarity, default: fn(&str) -> f64) -> M3 {
    match target.noise {
        Some(c) => transform_covariance(to_ref, &c),
        None => isotropic(default(&target.id)),
    }
}

pub fn register(input: &Input, opts: &Options) -> Result<Registration> {
    register_with_progress(input, opts, &|_, _| {})
}

/// As `register`, calling `on_level(k, levels)` as level k (0-based) starts.
pub fn register_with_progress(
    input: &Input,
    opts: &Options,
    on_level: &dyn Fn(usize, usize),
) -> Result<Registration> {
    let t0 = Instant::now();
    let gp = input.model;
    // 1. Landmarks in common, by id.
    let pairs: Vec<(&Landmark, &Landmark)> = input
        .target_landmarks
        .iter()
        .filter_map(|t| {
            input
                .reference_landmarks
                .iter()
                .find(|r| r.id == t.id)
                .map(|r| (r, t))
        })
        .collect();
    if pairs.len() < 3 {
        return Err(Error::msg(format!(
            "only {} target landmarks match reference landmark ids; at least 3 are needed for the alignment",
            pairs.len()
        )));
    }
    // 2. Similarity from reference to target; the target is registered in the reference frame.
    let from: Vec<[f64; 3]> = pairs.iter().map(|(r, _)| r.point).collect();
    let to: Vec<[f64; 3]> = pairs.iter().map(|(_, t)| t.point).collect();
    let to_target = match opts.align {
        Align::Similarity => similarity(&from, &to)?,
        Align::Rigid => rigid(&from, &to)?,
        Align::None => (
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            1.0,
            [0.0; 3],
        ),
    };
    let to_ref = invert(&to_target);
    let target_ref = input.target.transformed(|p| apply(&to_ref, p));
    let target = SurfaceIndex::new(&target_ref)?;
    let gpu = ClosestPointGpu::auto(&target)?;
    let backend = gpu.as_ref().map_or("CPU".to_string(), |g| g.describe());
    let surface = ClosestPoints {
        target: &target,
        gpu: gpu.as_ref(),
    };

    // 3. Landmark observations (deformations in the reference frame).
    let mut landmark_obs = Vec::new();
    for (r, t) in &pairs {
        let (at, q) = locate(&gp.reference, r.point);
        let y = apply(&to_ref, t.point);
        landmark_obs.push(Observation {
            at,
            value: [y[0] - q[0], y[1] - q[1], y[2] - q[2]],
            noise: landmark_noise(t, &to_ref, opts.landmark_noise),
        });
    }

    // 4. The data-term points: a fixed random subset of the reference vertices.
    let n = gp.n_points();
    let mut rng = rand::rngs::StdRng::seed_from_u64(opts.seed);
    let mut chosen: Vec<u32> = if n > opts.max_points {
        sample(&mut rng, n, opts.max_points)
            .into_iter()
            .map(|i| i as u32)
            .collect()
    } else {
        (0..n as u32).collect()
    };
    chosen.sort_unstable();
    let exempt: Vec<bool> = {
        let centres: Vec<[f64; 3]> = opts
            .hole_exempt_landmarks
            .iter()
            .filter_map(|id| {
                input
                    .reference_landmarks
                    .iter()
                    .find(|l| &l.id == id)
                    .map(|l| l.point)
            })
            .collect();
        chosen
            .iter()
            .map(|&v| {
                let p = gp.reference.positions[v as usize];
                centres.iter().any(|c| {
                    (0..3).map(|a| (p[a] - c[a]).powi(2)).sum::<f64>()
                        < opts.hole_exempt_radius.powi(2)
                })
            })
            .collect()
    };
    let lips: Vec<[f64; 3]> = pairs
        .iter()
        .filter(|(r, _)| opts.hole_exempt_landmarks.contains(&r.id))
        .map(|(_, t)| apply(&to_ref, t.point))
        .collect();
    let borders = Borders::find(&target_ref, &lips);
    // The reverse term needs the whole model surface, so then every vertex is a model point and
    // the forward term uses the chosen ones among them.
    let (points, forward): (ModelPoints, Vec<usize>) = if opts.symmetric {
        let forward = chosen.iter().map(|&v| v as usize).collect();
        (ModelPoints::new(gp, (0..n as u32).collect()), forward)
    } else {
        let forward = (0..chosen.len()).collect();
        (ModelPoints::new(gp, chosen), forward)
    };
    let mut reverse = if opts.symmetric {
        let tp = &target_ref.positions;
        let points = if tp.len() > opts.max_points {
            sample(&mut rng, tp.len(), opts.max_points)
                .into_iter()
                .map(|i| tp[i])
                .collect()
        } else {
            tp.clone()
        };
        Some(Reverse::new(&gp.reference, points)?)
    } else {
        None
    };
    let line_points: Vec<(String, u32)> = input
        .lines
        .map(|(rl, tl)| {
            rl.iter()
                .filter(|(name, _)| tl.contains_key(*name))
                .flat_map(|(name, vs)| vs.iter().map(move |&v| (name.clone(), v)))
                .collect()
        })
        .unwrap_or_default();
    let line_model = ModelPoints::new(gp, line_points.iter().map(|(_, v)| *v).collect());

    let mut reports = Vec::new();
    let landmark_post = gp.coefficient_posterior(&landmark_obs)?;
    // Start from the landmark posterior's mean.
    let mut alpha = landmark_post.mean.clone();
    for (k, level) in opts.levels.iter().enumerate() {
        on_level(k, opts.levels.len());
        let tl = Instant::now();
        // Line landmarks: pin each reference line vertex to its closest point on the target line.
        let post: CoefficientPosterior = if line_points.is_empty() {
            landmark_post.clone()
        } else {
            let (_, tlines) = input.lines.expect("line points come from lines");
            let current = line_model.positions(&alpha);
            let mut obs = landmark_obs.clone();
            for ((name, v), y) in line_points.iter().zip(&current) {
                let line: Vec<[f64; 3]> = tlines[name].iter().map(|&p| apply(&to_ref, p)).collect();
                let c = closest_on_polyline(*y, &line);
                let x = gp.reference.positions[*v as usize];
                obs.push(Observation {
                    at: vec![(*v, 1.0)],
                    value: [c[0] - x[0], c[1] - x[1], c[2] - x[2]],
                    noise: isotropic(opts.line_noise),
                });
            }
            gp.coefficient_posterior(&obs)?
        };
        let beta0 = post.beta_for(&alpha);
        let c = LandmarkTerm::weight(opts.landmark_floor, level.regularization);
        let anchor = if c > 0.0 {
            Some(LandmarkTerm::new(gp, &landmark_obs, &post)?)
        } else {
            None
        };
        // Masks: outliers (beyond the level's threshold) and holes (close to the target boundary).
        let all = points.positions(&post.alpha(&beta0));
        let positions: Vec<[f64; 3]> = forward.iter().map(|&i| all[i]).collect();
        let closest = surface.closest(&positions)?;
        let mask: Vec<bool> = closest
            .iter()
            .zip(&exempt)
            .map(|(c, &ex)| {
                let outlier = level.outlier_threshold.is_some_and(|t| c.distance > t);
                // Near a border, which one: the lips keep their points at the open mouth, and the
                // band is for holes (at the outer rim only points on it are dropped).
                let ex = ex
                    && borders
                        .mouth
                        .is_nearest_border(c.point, c.boundary_distance);
                let hole = !ex
                    && (c.on_boundary
                        || (c.boundary_distance < opts.hole_distance
                            && !borders
                                .outer
                                .is_nearest_border(c.point, c.boundary_distance)));
                !outlier && !hole
            })
            .collect();
        if !mask.iter().any(|m| *m) {
            return Err(Error::msg(
                "every model point was rejected as an outlier or hole: check the landmarks",
            ));
        }
        // The paper's memory of 10, and every level starts without curvature pairs. Carrying
        // them across levels (corrected for the change of η, `lbfgs::minimize_from`) with a
        // memory of 30 converges further in the 20 iterations (known-truth benchmark 0.44 mm
        // against 0.50), but on faces with expressions the closer fit costs correspondence
        // where the neutral prior cannot follow (ICT open mouths, Table I +0.27 mm): the
        // schedule's 20 iterations are part of its regularisation. So do 40 iterations per
        // level (benchmark 0.41 mm; real Table I 1.26 → 1.38, ICT 1.26 → 1.44; a model of 100
        // ICT faces 44.3° from the FaceKit's identity space against 40.5°).
        let lopts = lbfgs::Options {
            max_iterations: level.iterations,
            preconditioned: opts.gauss_newton,
            value_tolerance: VALUE_TOLERANCE,
            ..lbfgs::Options::default()
        };
        let pre = if opts.gauss_newton {
            Some(Preconditioner::new(
                &points,
                &forward,
                &post,
                &closest,
                &mask,
                target.mesh(),
                level.regularization,
                opts.huber_k,
                if opts.symmetric { 0.5 } else { 1.0 },
                anchor.as_ref().map(|a| a.hessian(c)),
            )?)
        } else {
            None
        };
        if let Some(r) = reverse.as_mut() {
            r.select(&all, level.outlier_threshold)?;
        }
        // The level's objective in β: the data term and prior, and the landmark term if floored.
        let mut objective = |beta: &[f64]| {
            let mut e = evaluate(
                &points,
                &forward,
                &post,
                beta,
                &mask,
                &surface,
                level.regularization,
                opts.huber_k,
                reverse.as_mut(),
            )?;
            if let Some(a) = &anchor {
                e.value += a.add(beta, c, &mut e.grad_beta);
            }
            Ok::<_, Error>(e)
        };
        let mut failure = None;
        let z0 = pre.as_ref().map_or(beta0.clone(), |p| p.to_z(&beta0));
        let out = lbfgs::minimize(z0, &lopts, |z| {
            let beta = &pre.as_ref().map_or(z.to_vec(), |p| p.to_beta(z));
            match objective(beta) {
                Ok(e) => match &pre {
                    Some(p) => (e.value, p.gradient(&e.grad_beta)),
                    None => (e.value, e.grad_beta),
                },
                Err(e) => {
                    failure = Some(e);
                    (f64::NAN, vec![0.0; beta.len()])
                }
            }
        });
        if let Some(e) = failure {
            return Err(e);
        }
        let beta = pre.as_ref().map_or(out.x.clone(), |p| p.to_beta(&out.x));
        alpha = post.alpha(&beta);
        let e = objective(&beta)?;
        let used: Vec<f64> = e
            .closest
            .iter()
            .zip(&mask)
            .filter(|(_, m)| **m)
            .map(|(c, _)| c.distance)
            .collect();
        reports.push(LevelReport {
            regularization: level.regularization,
            outlier_threshold: level.outlier_threshold,
            cost: out.value,
            points_used: used.len(),
            mean_distance: used.iter().sum::<f64>() / used.len() as f64,
            p95_distance: percentile(used, 0.95),
            iterations: out.iterations,
            evaluations: out.evaluations,
            gradient_norm: e.grad_beta.iter().map(|g| g * g).sum::<f64>().sqrt(),
            stop: out.stop,
            seconds: tl.elapsed().as_secs_f64(),
        });
    }

    // 5. The full registered mesh, back in the target's coordinates, and its distances.
    let u = gp.instance(&alpha);
    let registered_ref = gp.warp(&u);
    let mesh = registered_ref.transformed(|p| apply(&to_target, p));
    // A similarity scales every distance by its factor, so the reference-frame target (BVH and GPU
    // buffers already built) gives the target-frame distances without a second BVH.
    let distances: Vec<f64> = surface
        .closest(&registered_ref.positions)?
        .iter()
        .map(|c| c.distance * to_target.1)
        .collect();
    let report = Report {
        landmarks_used: pairs.len(),
        align: opts.align,
        similarity_scale: to_target.1,
        levels: reports,
        mean_distance: distances.iter().sum::<f64>() / distances.len() as f64,
        p95_distance: percentile(distances.clone(), 0.95),
        seconds: t0.elapsed().as_secs_f64(),
        backend,
    };
    Ok(Registration {
        mesh,
        distances,
        alpha,
        to_target,
        report,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_landmark_files_own_noise_is_carried_into_the_reference_frame() {
        // Target frame = 2 × reference frame: the reference sees a quarter of the variance.
        let to_ref: Similarity = (
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            0.5,
            [0.0; 3],
        );
        let given = Landmark {
            id: "30".into(),
            point: [0.0; 3],
            noise: Some([[4.0, 0.0, 0.0], [0.0, 8.0, 0.0], [0.0, 0.0, 12.0]]),
        };
        let n = landmark_noise(&given, &to_ref, ibug_landmark_noise);
        assert_eq!([n[0][0], n[1][1], n[2][2]], [1.0, 2.0, 3.0]);
        // Without one, the iBUG default for the id applies (3 mm² for brows).
        let brow = Landmark {
            id: "19".into(),
            point: [0.0; 3],
            noise: None,
        };
        let n = landmark_noise(&brow, &to_ref, ibug_landmark_noise);
        assert_eq!(n, isotropic(ibug_landmark_noise("19")));
        assert_eq!(n[0][0], 3.0);
    }
}
