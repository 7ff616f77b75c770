//! `facemorph bench landmarks`: the built-in landmarker on photos whose 68 iBUG points someone
//! else placed — the astronaut (dlib's points, in ../shared/data/images) and james's two camera
//! photos (his scan's 68 landmarks projected by the cameras `datasets::james` recovers) — its
//! 68 points through a model's mapping against theirs, as % of the outer-eye-corner distance, per
//! group; and the detector's and landmarker's time per photo.

use crate::datasets::james;
use crate::error::Result;
use crate::landmarker::mapping::Mapping;
use crate::landmarker::pipeline::Nets;
use image::RgbImage;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args, Clone, Debug)]
pub struct Setup {
    /// A model's landmark mapping (`facemorph landmark-mapping`).
    #[arg(long)]
    pub mapping: PathBuf,
    /// The networks' folder (default: `$FACEMORPH_NETS`, else the checkout's data/mediapipe).
    #[arg(long)]
    pub nets: Option<PathBuf>,
    /// ../shared/data (images/astronaut.png with astronaut_dlib68.pts, menpo3d/ with james).
    #[arg(long, default_value = "../shared/data")]
    pub data: PathBuf,
}

/// The iBUG groups reported: (name, ids).
pub const GROUPS: [(&str, std::ops::Range<usize>); 6] = [
    ("68", 0..68),
    ("inner 51", 17..68),
    ("jaw", 0..17),
    ("brows", 17..27),
    ("nose", 27..36),
    ("eyes+mouth", 36..68),
];

/// Outer eye corners, iBUG ids.
const OUTER_EYES: [usize; 2] = [36, 45];

pub struct Row {
    pub name: String,
    pub eyes_px: f64,
    /// Mean error of each of [`GROUPS`], % of the outer-eye distance; NaN: no face found.
    pub pct: Vec<f64>,
    /// Best of 5: detection + two landmark passes (ms).
    pub ms: f64,
}

/// A photo's name, pixels and someone else's iBUG points.
type Known = (String, RgbImage, Vec<(String, [f64; 2])>);

fn photos(data: &Path) -> Result<Vec<Known>> {
    let mut out = vec![];
    let astro = data.join("images/astronaut.png");
    if astro.is_file() {
        out.push((
            "astronaut (dlib points)".to_string(),
            crate::photo::read(&astro)?,
            crate::landmarks::read_2d(&data.join("images/astronaut_dlib68.pts"))?,
        ));
    }
    let menpo = data.join("menpo3d");
    if menpo.is_dir() {
        for p in james::load(&menpo)?.photos {
            out.push((format!("{} (scan's points)", p.name), p.image, p.landmarks));
        }
    }
    Ok(out)
}

pub fn run(s: &Setup) -> Result<Vec<Row>> {
    let nets = Nets::load(
        &s.nets
            .clone()
            .unwrap_or_else(crate::landmarker::pipeline::default_dir),
    )?;
    let mapping = Mapping::read(&s.mapping)?;
    let mut rows = vec![];
    for (name, image, truth) in photos(&s.data)? {
        let mut ms = f64::INFINITY;
        let mut faces = vec![];
        for _ in 0..5 {
            let t = Instant::now();
            faces = nets.faces(&image)?;
            ms = ms.min(t.elapsed().as_secs_f64() * 1e3);
        }
        let at = |id: usize| {
            truth
                .iter()
                .find(|(l, _)| *l == id.to_string())
                .map(|l| l.1)
        };
        let eyes_px = match (at(OUTER_EYES[0]), at(OUTER_EYES[1])) {
            (Some(a), Some(b)) => (a[0] - b[0]).hypot(a[1] - b[1]),
            _ => f64::NAN,
        };
        let errors: Vec<(usize, f64)> = match faces.first() {
            Some(f) => mapping
                .ibug(&f.points)
                .iter()
                .filter_map(|(id, p)| {
                    let i: usize = id.parse().ok()?;
                    let q = at(i)?;
                    Some((i, (p[0] - q[0]).hypot(p[1] - q[1])))
                })
                .collect(),
            None => vec![],
        };
        let pct = GROUPS
            .iter()
            .map(|(_, r)| {
                let v: Vec<f64> = errors
                    .iter()
                    .filter(|(i, _)| r.contains(i))
                    .map(|e| e.1)
                    .collect();
                100.0 * v.iter().sum::<f64>() / v.len() as f64 / eyes_px
            })
            .collect();
        rows.push(Row {
            name,
            eyes_px,
            pct,
            ms,
        });
    }
    Ok(rows)
}

pub fn report(s: &Setup, print: &mut dyn FnMut(String)) -> Result<()> {
    print(format!("machine: {}", super::machine()));
    print(format!(
        "mapping {}; mean 2-D error of each iBUG group, % of the outer-eye-corner distance",
        s.mapping.display()
    ));
    let rows = run(s)?;
    if rows.is_empty() {
        print(format!(
            "no photos with landmarks under {} (images/astronaut.png, menpo3d/)",
            s.data.display()
        ));
        return Ok(());
    }
    let mut head = format!("{:28} {:>8}", "photo", "eyes px");
    for (g, _) in GROUPS {
        head += &format!(" {g:>10}");
    }
    head += "  time (ms)";
    print(head);
    for r in &rows {
        let mut line = format!("{:28} {:8.1}", r.name, r.eyes_px);
        for v in &r.pct {
            line += &format!(" {v:10.2}");
        }
        line += &format!("  {:9.1}", r.ms);
        print(line);
    }
    Ok(())
}
