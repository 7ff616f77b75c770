//! `facemorph bench`: timings of the GPU stages against their CPU twins. Each measurement runs in
//! a child process of this binary (a hidden `--one…` flag), so peak memory is per run.

use facemorph::bench::{self, prior::Setup};
use facemorph::error::{Error, Result};
use facemorph::flags::count;
use facemorph::gpu::Backend;
use std::path::PathBuf;

/// Benchmarks that print timings and ratios against the CPU twin.
#[derive(clap::Subcommand)]
pub enum Args {
    /// Photo fitting against known parameters: faces drawn from the model over crops of a real
    /// photo, fitted from the image and 2-px-noisy landmarks (landmark chain only, then in full):
    /// shape, pose and landmark errors, and the full fit's time.
    Fit {
        /// The model (BFM-2017 layout with the 68 iBUG landmarks, e.g. out/model/ict-model.h5).
        #[arg(long)]
        model: PathBuf,
        /// A photo whose crops are the backgrounds (e.g. ../shared/data/images/astronaut.png).
        #[arg(long)]
        background: PathBuf,
        /// Faces drawn and fitted (1–1000).
        #[arg(long, default_value_t = 10, value_parser = count(1, 1000), allow_negative_numbers = true)]
        faces: usize,
        #[command(flatten)]
        settings: facemorph::fit::settings::Settings,
    },
    /// Photo fitting judged in 3-D against real scans: menpo3d's james as photographed (the two
    /// camera photos in his texture) and rendered, and held-out ICT FaceKit identities rendered;
    /// each fitted from its landmarks and in full, and measured against its scan as NoW does.
    FitScans {
        /// The model (BFM-2017 layout with the 68 iBUG landmarks, e.g. out/model/ict-model.h5).
        #[arg(long)]
        model: PathBuf,
        #[command(flatten)]
        faces: bench::scan_fit::Faces,
        #[command(flatten)]
        settings: facemorph::fit::settings::Settings,
    },
    /// The built-in landmarker on photos with someone else's 68 points (the astronaut's dlib
    /// points, james's scan's points projected): its 68 through a model's mapping against theirs
    /// per group, % of the outer-eye distance, and the time per photo.
    Landmarks {
        #[command(flatten)]
        setup: bench::landmarks::Setup,
    },
    /// Known-truth correspondence (Gaussian and face prior, three target extents), then
    /// Algorithm 1's time at ~10k and full resolution with a rank-1000 face prior, GPU and CPU twin.
    Register {
        #[command(flatten)]
        setup: Setup,
        #[command(flatten)]
        truth: bench::correspondence::Setup,
        /// Only the known-truth correspondence part.
        #[arg(long)]
        truth_only: bool,
        /// Internal: run one measurement on this prior.
        #[arg(long, hide = true)]
        one_prior: Option<PathBuf>,
    },
    /// The face prior to rank 1000 at ~10k and full resolution, GPU and CPU twin.
    Prior {
        #[command(flatten)]
        setup: Setup,
        /// Internal: run one measurement in this process.
        #[arg(long, hide = true, value_parser = count(1, 100_000_000))]
        one: Option<usize>,
        #[arg(long, value_enum, default_value = "auto", hide = true)]
        backend: Backend,
    },
    /// Image-likelihood evaluations per second (shape, pose and light proposals) at 256², 384²
    /// and 512² on a ~50k-vertex synthetic face, then at 384² on the ~15k-vertex mesh a fit
    /// renders: GPU, a render-pipeline baseline and the CPU twin, with the time per stage.
    Render {
        /// Small sizes and a few evaluations (CI): figures, not timings.
        #[arg(long)]
        quick: bool,
    },
    /// Closest points of registration-like queries: the host twin on all threads vs the GPU stage.
    ClosestPoint {
        /// Queries per mesh (1–10000000).
        #[arg(short, default_value_t = 50_000, value_parser = count(1, 10_000_000), allow_negative_numbers = true)]
        n: usize,
        /// Folder with menpo3d/james.obj (../shared/data); synthetic meshes without it.
        #[arg(long)]
        data: Option<PathBuf>,
    },
    /// A model built from registrations of ICT FaceKit faces against the FaceKit's identity
    /// space: principal angles of the leading components and both variance spectra (PNG).
    IctModel {
        #[command(flatten)]
        setup: bench::ict_model::Setup,
    },
}

fn own_exe() -> Result<PathBuf> {
    std::env::current_exe().map_err(|e| Error::msg(format!("cannot find own executable: {e}")))
}

pub fn run(a: Args) -> Result<()> {
    match a {
        Args::Fit {
            model,
            background,
            faces,
            settings,
        } => bench::fit::report(&model, &background, faces, &settings, &mut print),
        Args::Landmarks { setup } => bench::landmarks::report(&setup, &mut print),
        Args::FitScans {
            model,
            faces,
            settings,
        } => bench::scan_fit::report(&model, &faces, &settings, &mut print),
        Args::IctModel { setup } => bench::ict_model::report(&setup, &mut print),
        Args::Prior {
            setup,
            one: Some(size),
            backend,
        } => {
            println!("{}", bench::prior::measure(&setup, size, backend)?.line());
            Ok(())
        }
        Args::Prior { setup, .. } => bench::prior::report(&own_exe()?, &setup, &mut print),
        Args::Register {
            setup,
            one_prior: Some(p),
            ..
        } => {
            println!("{}", bench::register::measure(&p, &setup.landmarks)?.line());
            Ok(())
        }
        Args::Register {
            setup,
            truth,
            truth_only,
            ..
        } => {
            bench::correspondence::report(&setup, &truth, &mut print)?;
            if truth_only {
                return Ok(());
            }
            bench::register::report(&own_exe()?, &setup, &mut print)
        }
        Args::Render { quick } => {
            let setup = if quick {
                bench::render::Setup::quick()
            } else {
                bench::render::Setup::full()
            };
            bench::render::report(&setup, &mut print)
        }
        Args::ClosestPoint { n, data } => bench::closest_point(n, data.as_deref(), &mut print),
    }
}

fn print(line: String) {
    println!("{line}");
}
