//! `facemorph expression-fields`: expression shapes on the reference from a blendshape rig in
//! another topology (see `facemorph::register::expressions`).

use facemorph::gp::file::read_gp;
use facemorph::landmarks;
use facemorph::register::expressions::{expression_fields, NeutralLandmarks, Rig};
use facemorph::Result;
use std::path::PathBuf;

/// Expression shapes on the reference from a blendshape rig in another topology: register the
/// reference to the rig's neutral and transfer each expression's displacement.
#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    prior: PathBuf,
    #[arg(long)]
    reference_landmarks: PathBuf,
    /// The rig's neutral mesh.
    #[arg(long)]
    neutral: PathBuf,
    /// Landmarks on the neutral, matched to the reference's by id…
    #[arg(long)]
    landmarks: Option<PathBuf>,
    /// …or the neutral's vertex indices of landmarks "0", "1", … (ranges allowed).
    #[arg(long)]
    landmark_vertices: Option<String>,
    /// Folder of expression meshes in the neutral's topology.
    #[arg(long)]
    expressions: PathBuf,
    /// Use only these vertices of the rig (e.g. the face area, "0-9408" for ICT FaceKit).
    #[arg(long)]
    keep_vertices: Option<String>,
    #[arg(short, long, value_parser = facemorph::flags::output_folder)]
    output: PathBuf,
}

pub fn run(a: Args) -> Result<()> {
    let mut inputs = vec![
        ("--prior", a.prior.as_path()),
        ("--reference-landmarks", &a.reference_landmarks),
        ("--neutral", &a.neutral),
        ("--expressions", &a.expressions),
    ];
    inputs.extend(a.landmarks.as_deref().map(|p| ("--landmarks", p)));
    facemorph::output::guard::apart(&[("-o", &a.output)], &inputs)?;
    facemorph::output::check_folder(&a.output)?;
    let (gp, _) = read_gp(&a.prior)?;
    let ref_lms = landmarks::read(&a.reference_landmarks)?;
    let lms = match (a.landmarks, a.landmark_vertices) {
        (Some(p), None) => {
            let l = landmarks::read_3d(&p)?;
            landmarks::check_3d(&p, &l)?;
            NeutralLandmarks::Points(l)
        }
        (None, Some(spec)) => NeutralLandmarks::Vertices(spec),
        _ => facemorph::bail!(
            "give the neutral's landmarks with exactly one of --landmarks or --landmark-vertices"
        ),
    };
    let rig = Rig {
        prior: &gp,
        reference_landmarks: &ref_lms,
        neutral: a.neutral,
        landmarks: lms,
        expressions: a.expressions,
        keep_vertices: a.keep_vertices,
        options: Default::default(),
    };
    let f = expression_fields(&rig, &a.output)?;
    println!(
        "expression-fields: registered the reference to {} (mean distance {:.3}, p95 {:.3})",
        rig.neutral.display(),
        f.registration.mean_distance,
        f.registration.p95_distance
    );
    for s in &f.skipped {
        eprintln!("expression-fields: skipping {s}");
    }
    println!(
        "expression-fields: wrote {} expression shapes on the reference to {}",
        f.written.len(),
        a.output.display()
    );
    Ok(())
}
