//! `facemorph`: Gaussian-process morphable face models from the command line.

mod cli;

use clap::{Parser, Subcommand};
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

#[derive(Subcommand)]
enum Command {
    Prior(cli::prior::Args),
    ExpressionFields(facemorph::register::expressions::Files),
    Sample(cli::sample::Args),
    Posterior(cli::posterior::Args),
    Register(cli::register::Args),
    BuildModel(cli::build_model::Args),
    Fit(cli::fit::Args),
    Landmarks(cli::landmarks::Args),
    Relabel(cli::relabel::Args),
    LandmarkMapping(cli::landmark_mapping::Args),
    Info(cli::info::Args),
    View(cli::view::Args),
    PrepareReference(cli::reference::Args),
    IctTargets(cli::ict::Args),
    #[command(subcommand)]
    Eval(cli::eval::Args),
    #[command(subcommand)]
    Bench(cli::bench::Args),
}

fn main() -> ExitCode {
    // Die quietly of SIGPIPE like other Unix tools (`facemorph info m.h5 | head -1`) instead of
    // panicking in println! on EPIPE; Rust ignores the signal by default. Files are written
    // before anything is printed, so no output is lost either way.
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to the default before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => clap_exit(e),
    };
    let r = match cli.command {
        Command::Prior(a) => cli::prior::run(a),
        Command::ExpressionFields(a) => cli::expressions::run(a),
        Command::Sample(a) => cli::sample::run(a),
        Command::Posterior(a) => cli::posterior::run(a),
        Command::Register(a) => cli::register::run(a),
        Command::BuildModel(a) => cli::build_model::run(a),
        Command::Fit(a) => cli::fit::run(a),
        Command::Landmarks(a) => cli::landmarks::run(a),
        Command::Relabel(a) => cli::relabel::run(a),
        Command::LandmarkMapping(a) => cli::landmark_mapping::run(a),
        Command::Info(a) => cli::info::run(a),
        Command::View(a) => cli::view::run(a),
        Command::PrepareReference(a) => cli::reference::run(a),
        Command::IctTargets(a) => cli::ict::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Bench(a) => cli::bench::run(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            if e.kind() == facemorph::error::ErrorKind::Usage {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// Help and version as clap prints them; a malformed command line as one line (`error: …`, its
/// tips joined on, without the usage block) and exit 2, like every other refusal.
fn clap_exit(e: clap::Error) -> ! {
    use clap::error::ErrorKind as K;
    if matches!(
        e.kind(),
        K::DisplayHelp | K::DisplayVersion | K::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        e.exit()
    }
    let text = e.render().to_string();
    let parts: Vec<String> = text
        .split("\n\n")
        .map(|p| {
            p.lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect::<Vec<_>>()
                .join(" ")
        })
        .filter(|p| !p.is_empty() && !p.starts_with("Usage:") && !p.starts_with("For more"))
        .collect();
    eprintln!("{}", parts.join("; "));
    std::process::exit(2)
}
