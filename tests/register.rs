//! Algorithm 1 end to end on synthetic faces with known correspondence.

mod common;

use facemorph::gp::{LowRankGp, Stop};
use facemorph::gpu::Backend;
use facemorph::kernel::Kernel;
use facemorph::landmarks::Landmark;
use facemorph::register::{register, Input, Options};
use rand::SeedableRng;

fn model() -> LowRankGp {
    let mesh = common::symmetric_grid(30, 80.0);
    let k = 64.0 * Kernel::bspline(-5) + 16.0 * Kernel::bspline(-4);
    LowRankGp::pivoted_cholesky(
        &k,
        &mesh,
        Stop {
            max_rank: 150,
            variance: 1.0,
        },
        Backend::Auto,
        |_| {},
    )
    .unwrap()
    .0
}

/// Algorithm 1 from the reference landmarks to the target's of the same ids.
fn register_to(
    gp: &LowRankGp,
    ref_lms: &[Landmark],
    target: &facemorph::mesh::TriangleMesh,
    tgt_lms: &[Landmark],
    lines: Option<(
        &std::collections::BTreeMap<String, Vec<u32>>,
        &facemorph::register::lines::Lines,
    )>,
    opts: &Options,
) -> facemorph::register::Registration {
    register(
        &Input {
            model: gp,
            reference_landmarks: ref_lms,
            target,
            target_landmarks: tgt_lms,
            lines,
        },
        opts,
    )
    .unwrap()
}

fn landmarks_at(mesh: &facemorph::mesh::TriangleMesh, ids: &[usize]) -> Vec<Landmark> {
    ids.iter()
        .map(|&v| Landmark {
            id: format!("v{v}"),
            point: mesh.positions[v],
            noise: None,
        })
        .collect()
}

#[test]
fn recovers_a_sample_of_its_own_prior_under_a_similarity() {
    let gp = model();
    let mut rng = rand::rngs::StdRng::seed_from_u64(4);
    let truth = gp.warp(&gp.sample(&mut rng));
    // Move the target: rotate 20° about y, scale to centimetres, shift.
    let (c, s) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
    let target = truth.transformed(|p| {
        [
            0.1 * (c * p[0] + s * p[2]) + 3.0,
            0.1 * p[1] - 1.0,
            0.1 * (-s * p[0] + c * p[2]) + 7.0,
        ]
    });
    let ids = [0, 29, 870, 899, 465, 300, 610];
    let ref_lms = landmarks_at(&gp.reference, &ids);
    let tgt_lms = landmarks_at(&target, &ids);
    let opts = Options {
        hole_distance: 0.0,
        ..Options::default()
    };
    let r = register_to(&gp, &ref_lms, &target, &tgt_lms, None, &opts);
    let mean_dist = r.distances.iter().sum::<f64>() / r.distances.len() as f64;
    assert!(
        mean_dist < 0.01,
        "mean distance {mean_dist} cm; report {:?}",
        r.report
    );
    // The surface constrains only the normal direction; the landmarks pin the tangential one.
    for &v in &ids {
        let e = (0..3)
            .map(|k| (r.mesh.positions[v][k] - target.positions[v][k]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(e < 0.1, "landmark vertex {v} is {e} cm from its target");
    }
    assert_eq!(r.report.levels.len(), 6);
    assert!((r.report.similarity_scale - 0.1).abs() < 0.01);
}

#[test]
fn drops_holes_and_outlier_spikes() {
    let gp = model();
    let mut rng = rand::rngs::StdRng::seed_from_u64(8);
    let truth = gp.warp(&gp.sample(&mut rng));
    // Cut a hole in the target and add spikes: registration must not be pulled into either.
    let mut target = truth.clone();
    let hole: Vec<bool> = target
        .positions
        .iter()
        .map(|p| (p[0] - 20.0).powi(2) + (p[1] - 10.0).powi(2) < 15f64.powi(2))
        .collect();
    target
        .triangles
        .retain(|t| !t.iter().any(|&v| hole[v as usize]));
    for (i, p) in target.positions.iter_mut().enumerate() {
        if i % 97 == 5 && !hole[i] {
            p[2] += 25.0;
        }
    }
    let ids = [0, 29, 870, 899, 465, 300, 610];
    let ref_lms = landmarks_at(&gp.reference, &ids);
    let tgt_lms = landmarks_at(&truth, &ids);
    let r = register_to(
        &gp,
        &ref_lms,
        &target,
        &tgt_lms,
        None,
        &Options {
            hole_distance: 3.0,
            ..Options::default()
        },
    );
    // Distance of each registered vertex to the true (complete, spike-free) surface.
    let truth_surface = facemorph::closest_point::SurfaceIndex::new(&truth).unwrap();
    let err: Vec<f64> = truth_surface
        .closest_all(&r.mesh.positions)
        .iter()
        .map(|c| c.distance)
        .collect();
    let in_hole: f64 = err
        .iter()
        .zip(&hole)
        .filter(|(_, h)| **h)
        .map(|(e, _)| e)
        .sum::<f64>()
        / hole.iter().filter(|h| **h).count() as f64;
    // Away from the hole and the outer border (both are target boundary, where points are dropped).
    let inner = |v: usize| (2..28).contains(&(v % 30)) && (2..28).contains(&(v / 30));
    let away: Vec<f64> = err
        .iter()
        .enumerate()
        .filter(|(v, _)| !hole[*v] && inner(*v))
        .map(|(_, e)| *e)
        .collect();
    let elsewhere = away.iter().sum::<f64>() / away.len() as f64;
    assert!(
        elsewhere < 0.2,
        "mean distance to the true surface away from the hole {elsewhere} mm"
    );
    assert!(
        in_hole < 2.0,
        "mean distance to the true surface inside the hole {in_hole} mm (the prior should fill it)"
    );
    let last = r.report.levels.last().unwrap();
    assert!(
        last.points_used < gp.n_points() - 40,
        "holes and spikes were not dropped: {} points used",
        last.points_used
    );
}

#[test]
fn line_landmarks_pin_the_reference_line_to_the_target_line() {
    let gp = model();
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let truth = gp.warp(&gp.sample(&mut rng));
    // The reference's row 15 is a "lip contour"; the target annotates where it truly went.
    let row: Vec<u32> = (0..30).map(|i| 15 * 30 + i).collect();
    let target_line: Vec<[f64; 3]> = row.iter().map(|&v| truth.positions[v as usize]).collect();
    let mut ref_lines = std::collections::BTreeMap::new();
    ref_lines.insert("lip".to_string(), row.clone());
    let mut tgt_lines = std::collections::BTreeMap::new();
    tgt_lines.insert("lip".to_string(), target_line.clone());
    let ids = [0, 29, 870, 899];
    let ref_lms = landmarks_at(&gp.reference, &ids);
    let tgt_lms = landmarks_at(&truth, &ids);
    let opts = Options {
        hole_distance: 0.0,
        ..Options::default()
    };
    let line_error = |lines| {
        let r = register_to(&gp, &ref_lms, &truth, &tgt_lms, lines, &opts);
        row.iter()
            .map(|&v| {
                let p = r.mesh.positions[v as usize];
                let q = facemorph::register::lines::closest_on_polyline(p, &target_line);
                (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt()
            })
            .sum::<f64>()
            / row.len() as f64
    };
    let with = line_error(Some((&ref_lines, &tgt_lines)));
    let without = line_error(None);
    assert!(
        with < 0.5,
        "line vertices are {with} mm from the target line"
    );
    assert!(
        with < 0.5 * without,
        "lines did not help: {with} mm with, {without} mm without"
    );
}

#[test]
fn gauss_newton_levels_recover_the_sliding_that_the_surface_cannot_see() {
    // On a nearly flat face the x/y part of a deformation slides the surface along itself: the
    // distance term has no curvature there, only the regulariser has, and plain L-BFGS leaves most
    // of it where the first, strongly regularised levels put it. Both run the paper's schedule
    // down to 1e-6 with its landmark weights, where the Gauss–Newton levels are held back by
    // neither floor.
    let gp = model();
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let truth = gp.warp(&gp.sample(&mut rng));
    let ids = [0, 29, 870, 899, 465];
    let ref_lms = landmarks_at(&gp.reference, &ids);
    let tgt_lms = landmarks_at(&truth, &ids);
    let error = |gauss_newton: bool| {
        let r = register_to(
            &gp,
            &ref_lms,
            &truth,
            &tgt_lms,
            None,
            &Options {
                hole_distance: 0.0,
                gauss_newton,
                ..Options::default()
            },
        );
        r.mesh
            .positions
            .iter()
            .zip(&truth.positions)
            .map(|(a, b)| facemorph::vec3::dist(*a, *b))
            .sum::<f64>()
            / truth.positions.len() as f64
    };
    let (gn, plain) = (error(true), error(false));
    eprintln!("correspondence error: Gauss–Newton {gn:.4} mm, plain L-BFGS {plain:.4} mm");
    assert!(gn < 0.5 * plain, "Gauss–Newton {gn} mm, plain {plain} mm");
}
