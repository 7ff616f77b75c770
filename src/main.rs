//! `facemorph`: Gaussian-process morphable face models from the command line.

use clap::{Parser, Subcommand};
use facemorph::cli;
use facemorph::gpu::Backend;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "facemorph",
    version,
    about = "Gaussian-process morphable face models on the GPU (WebGPU/Vulkan)"
)]
#[command(
    long_about = "Gaussian-process morphable face models on the GPU (WebGPU/Vulkan).\n\n\
A typical session:\n  \
facemorph prepare-reference --template data/menpo3d/template.ply --landmarks data/menpo3d/template.ljson \\\n      --size-from data/menpo3d/james.ljson -o data/example\n  \
facemorph prior --reference data/example/reference.ply --landmarks data/example/reference.json \\\n      --config assets/face-prior.toml --rank 1000 -o prior.h5\n  \
facemorph sample prior.h5 -n 8 --seed 1 -o samples/\n  \
facemorph posterior prior.h5 --landmarks data/example/reference.json --targets target.json -o post.h5\n  \
facemorph info prior.h5\n\n\
Models are statismo HDF5 files (readable by scalismo). The GPU is used when a Vulkan device exists;\n\
set FACEMORPH_BACKEND=cpu to force the CPU twins."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum BackendArg {
    Auto,
    Gpu,
    Cpu,
}

impl From<BackendArg> for Backend {
    fn from(b: BackendArg) -> Backend {
        match b {
            BackendArg::Auto => Backend::Auto,
            BackendArg::Gpu => Backend::Gpu,
            BackendArg::Cpu => Backend::Cpu,
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Build a low-rank GP prior of deformations on a reference mesh and save it (statismo HDF5).
    Prior {
        /// Reference mesh (.ply or .obj), in millimetres.
        #[arg(long)]
        reference: PathBuf,
        /// Reference landmarks (.json, .ljson, .pts, .tlms, .csv); needed when the config has regions.
        #[arg(long)]
        landmarks: Option<PathBuf>,
        /// Prior configuration (TOML), e.g. assets/face-prior.toml or assets/gaussian-prior.toml.
        #[arg(long)]
        config: PathBuf,
        /// Number of basis functions to keep (the paper uses 1000 for a face).
        #[arg(long, default_value_t = 1000)]
        rank: usize,
        /// Stop earlier, once this fraction of the total variance is captured (e.g. 0.99).
        #[arg(long)]
        variance: Option<f64>,
        /// Low-rank method.
        #[arg(long, value_enum, default_value = "pivoted-cholesky")]
        method: cli::prior::Method,
        /// Inducing vertices for --method nystrom (default: 2/3 of the rank).
        #[arg(long)]
        inducing: Option<usize>,
        /// Where kernel entries are evaluated.
        #[arg(long, value_enum, default_value = "auto")]
        backend: BackendArg,
        /// Folder of expression shapes in the reference topology (from `expression-fields`): adds
        /// their sample covariance to the prior, the core expression prior.
        #[arg(long)]
        expressions: Option<PathBuf>,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Expression shapes on the reference from a blendshape rig in another topology: register the
    /// reference to the rig's neutral and transfer each expression's displacement.
    ExpressionFields {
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
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Draw random faces from a model: PLY meshes and a PNG contact sheet (mean first).
    Sample {
        model: PathBuf,
        #[arg(short, default_value_t = 8)]
        n: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output folder.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Condition a model on landmarks: reference landmarks move to the target landmarks of the same id.
    Posterior {
        model: PathBuf,
        /// Landmarks on the model's reference.
        #[arg(long)]
        landmarks: PathBuf,
        /// Where those landmarks are observed (same ids).
        #[arg(long)]
        targets: PathBuf,
        /// Landmark noise variance in mm² where the target file gives none.
        #[arg(long, default_value_t = 1.0)]
        noise: f64,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Register the model to every target (Algorithm 1): a folder of meshes with landmark files of
    /// the same stem (and optional <stem>.lines.json), or a manifest of `mesh,landmarks[,lines]`.
    Register {
        /// The prior (or any low-rank model) to fit, statismo .h5.
        #[arg(long)]
        prior: PathBuf,
        /// Landmarks on the model's reference, matched to the targets' by id.
        #[arg(long)]
        reference_landmarks: PathBuf,
        /// Line landmarks on the reference ({"name": [[x, y, z], …]}), matched to targets' by name.
        #[arg(long)]
        reference_lines: Option<PathBuf>,
        /// Folder or manifest of targets.
        #[arg(long)]
        targets: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// Skip targets whose results already exist (after a killed or partial run).
        #[arg(long)]
        resume: bool,
        /// Process only targets i, i+n, i+2n, … (e.g. a SLURM array's task id / count).
        #[arg(long)]
        shard: Option<String>,
        /// At most this many model points in the data term (a fixed random subset).
        #[arg(long, default_value_t = 20000)]
        max_points: usize,
        /// L-BFGS iterations per level of the schedule.
        #[arg(long, default_value_t = 20)]
        iterations: usize,
        /// Drop points whose closest target point is within this distance (mm) of a hole or border.
        #[arg(long, default_value_t = 8.0)]
        hole_distance: f64,
        /// Skip the comparison pictures.
        #[arg(long)]
        no_pictures: bool,
    },
    /// Give a landmark file's points new ids, in file order ("0-16,36-47,…" ranges or names).
    Relabel {
        input: PathBuf,
        output: PathBuf,
        #[arg(long)]
        ids: String,
    },
    /// Describe a model (.h5), mesh (.ply/.obj) or landmark file.
    Info { file: PathBuf },
    /// Open a prior or model (.h5), a mesh (.ply/.obj), a registration or a fit folder in the
    /// viewer (needs `cargo build --release -p facemorph-viewer`).
    View {
        file: PathBuf,
        /// Options passed on to facemorph-viewer (e.g. --size 1600x1000).
        #[arg(last = true)]
        viewer_args: Vec<String>,
    },
    /// Normalise the example reference face: millimetres, mirror plane at x = 0, y up, z out.
    PrepareReference {
        #[arg(long)]
        template: PathBuf,
        #[arg(long)]
        landmarks: PathBuf,
        /// 68 landmarks of a real face in mm (james.ljson) that set the size.
        #[arg(long)]
        size_from: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Synthetic targets with known truth from the ICT FaceKit model: meshes (mm), 68 iBUG landmarks
    /// and <name>.truth.json (identity coefficients, expression weights, holes).
    IctTargets {
        /// The extracted ICT FaceKit folder (ict_facekit/ from ict-facekit.tar.xz).
        #[arg(long)]
        facekit: PathBuf,
        #[arg(short, default_value_t = 20)]
        n: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// How many targets get a hole (10–15 mm radius) and vertex noise.
        #[arg(long, default_value_t = 4)]
        holes: usize,
        /// σ (mm) of the Gaussian vertex noise on the holed targets.
        #[arg(long, default_value_t = 0.1)]
        noise: f64,
        /// Crop to FaceKit vertices 0..N (9409: the full face area; 6706: the narrow one).
        #[arg(long, default_value_t = facemorph::cli::ict::FACE_VERTICES)]
        face_vertices: usize,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Evaluate a folder of registrations (the output of `register`).
    Eval {
        #[command(subcommand)]
        what: EvalWhat,
    },
    /// Benchmarks that print timings and ratios against the CPU twin.
    Bench {
        #[command(subcommand)]
        what: BenchWhat,
    },
}

#[derive(Subcommand)]
enum EvalWhat {
    /// Landmark distances per face region (the paper's Table I): reference landmarks carried to
    /// each registration vs. the target's landmarks of the same id. Writes OUT/eval-landmarks.json.
    Landmarks {
        /// The registration output folder (register -o).
        #[arg(long)]
        registrations: PathBuf,
        /// The targets registered (folder or manifest, as given to register).
        #[arg(long)]
        targets: PathBuf,
        #[arg(long)]
        reference_landmarks: PathBuf,
        /// The prior registered with (its representer is the reference), or the reference mesh.
        #[arg(long)]
        prior: PathBuf,
    },
    /// Per-vertex error against known correspondence: TRUTH/<name>.ply in the reference topology.
    /// Writes OUT/eval-correspondence.json.
    Correspondence {
        #[arg(long)]
        registrations: PathBuf,
        #[arg(long)]
        truth: PathBuf,
    },
}

#[derive(Subcommand)]
enum BenchWhat {
    /// Algorithm 1 at ~10k and full resolution with a rank-1000 face prior, GPU and CPU twin.
    Register {
        #[arg(long, default_value = "data/example/reference.ply")]
        reference: PathBuf,
        #[arg(long, default_value = "data/example/reference.json")]
        landmarks: PathBuf,
        #[arg(long, default_value = "assets/face-prior.toml")]
        config: PathBuf,
        #[arg(long, default_value_t = 1000)]
        rank: usize,
        #[arg(long, value_delimiter = ',', default_value = "10000,1000000")]
        sizes: Vec<usize>,
        /// Internal: run one measurement on this prior.
        #[arg(long, hide = true)]
        one_prior: Option<PathBuf>,
    },
    /// The face prior to rank 1000 at ~10k and full resolution, GPU and CPU twin.
    Prior {
        #[arg(long, default_value = "data/example/reference.ply")]
        reference: PathBuf,
        #[arg(long, default_value = "data/example/reference.json")]
        landmarks: PathBuf,
        #[arg(long, default_value = "assets/face-prior.toml")]
        config: PathBuf,
        #[arg(long, default_value_t = 1000)]
        rank: usize,
        /// Vertex counts to run (decimated from the reference; larger than it = full).
        #[arg(long, value_delimiter = ',', default_value = "10000,1000000")]
        sizes: Vec<usize>,
        /// Internal: run one measurement in this process.
        #[arg(long, hide = true)]
        one: Option<usize>,
        #[arg(long, value_enum, default_value = "auto", hide = true)]
        backend: BackendArg,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Bench {
            what:
                BenchWhat::Register {
                    reference,
                    landmarks,
                    config,
                    rank,
                    sizes,
                    one_prior,
                },
        } => match one_prior {
            Some(p) => cli::bench::register_one(&p, &landmarks),
            None => cli::bench::register_bench(&cli::bench::BenchArgs {
                reference,
                landmarks: Some(landmarks),
                config,
                rank,
                sizes,
            }),
        },
        Command::Prior {
            reference,
            landmarks,
            config,
            rank,
            variance,
            method,
            inducing,
            backend,
            expressions,
            output,
        } => {
            let o = cli::prior::Options {
                reference,
                landmarks,
                config,
                rank,
                variance,
                method,
                inducing,
                backend: backend.into(),
                quiet: false,
                expressions,
            };
            cli::prior::run(&o, &output)
        }
        Command::Sample {
            model,
            n,
            seed,
            output,
        } => cli::sample::run(&model, n, seed, &output),
        Command::Posterior {
            model,
            landmarks,
            targets,
            noise,
            output,
        } => cli::posterior::run(&model, &landmarks, &targets, noise, &output),
        Command::Register {
            prior,
            reference_landmarks,
            reference_lines,
            targets,
            output,
            resume,
            shard,
            max_points,
            iterations,
            hole_distance,
            no_pictures,
        } => {
            let mut options = facemorph::register::Options {
                max_points,
                hole_distance,
                ..Default::default()
            };
            for l in &mut options.levels {
                l.iterations = iterations;
            }
            cli::register::run(&cli::register::BatchArgs {
                prior,
                reference_landmarks,
                reference_lines,
                targets,
                output,
                resume,
                shard,
                options,
                pictures: !no_pictures,
            })
        }
        Command::Relabel { input, output, ids } => cli::relabel::run(&input, &output, &ids),
        Command::ExpressionFields {
            prior,
            reference_landmarks,
            neutral,
            landmarks,
            landmark_vertices,
            expressions,
            keep_vertices,
            output,
        } => cli::expressions::run(&cli::expressions::Args {
            prior,
            reference_landmarks,
            neutral,
            landmarks,
            landmark_vertices,
            expressions,
            keep_vertices,
            output,
            options: Default::default(),
        }),
        Command::Info { file } => cli::info::run(&file),
        Command::View { file, viewer_args } => cli::view::run(&file, &viewer_args),
        Command::IctTargets {
            facekit,
            n,
            seed,
            holes,
            noise,
            face_vertices,
            output,
        } => cli::ict::run(&cli::ict::Args {
            facekit,
            options: cli::ict::GenOptions {
                n,
                seed,
                holes,
                noise,
            },
            face_vertices,
            output,
        }),
        Command::Eval {
            what:
                EvalWhat::Landmarks {
                    registrations,
                    targets,
                    reference_landmarks,
                    prior,
                },
        } => cli::eval::landmarks(&cli::eval::LandmarkArgs {
            registrations,
            targets,
            reference_landmarks,
            prior,
        })
        .map(|_| ()),
        Command::Eval {
            what:
                EvalWhat::Correspondence {
                    registrations,
                    truth,
                },
        } => cli::eval::correspondence(&registrations, &truth).map(|_| ()),
        Command::PrepareReference {
            template,
            landmarks,
            size_from,
            output,
        } => cli::reference::run(&template, &landmarks, &size_from, &output),
        Command::Bench {
            what:
                BenchWhat::Prior {
                    reference,
                    landmarks,
                    config,
                    rank,
                    sizes,
                    one,
                    backend,
                },
        } => {
            let a = cli::bench::BenchArgs {
                reference,
                landmarks: Some(landmarks),
                config,
                rank,
                sizes,
            };
            match one {
                Some(size) => cli::bench::one(&a, size, backend.into()),
                None => cli::bench::run(&a),
            }
        }
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
