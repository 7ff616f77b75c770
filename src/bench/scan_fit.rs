//! Photo fitting judged in 3-D against real geometry: photos of faces whose scans are known, each
//! fitted from its landmarks alone and in full, every fitted face measured against the scan as
//! NoW does (`eval::scan_error`) beside what no fit gives (the model's mean, the reference).
//!
//! The photos: menpo3d's james as photographed (`datasets::james`: the two camera photos inside
//! its texture, their cameras recovered from the scan, its landmarks projected), and renderings of
//! scans under a random pose (yaw ±45°), light and lens, over crops of a background photo — james
//! in his texture's colours, and ICT FaceKit identities drawn with another seed than any model
//! of `scripts/build-model` saw, in a plain skin colour with brows, eyes and lips painted at
//! their landmarks (`landmarks::paint`: a face detector must read them as faces).

use crate::datasets::{ict, james};
use crate::error::{Error, Result};
use crate::eval::scan_error::{Scan, ScanError};
use crate::fit::face::FitModel;
use crate::fit::run::{self, Options};
use crate::mesh::texture::TexturedMesh;
use crate::mesh::TriangleMesh;
use crate::render::camera::Camera;
use crate::render::engine::CpuRenderer;
use crate::render::likelihood::{PixelModel, Target};
use crate::render::morphable::{Basis, Morphable};
use crate::render::scene::Scene;
use image::RgbImage;
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// iBUG-68's nose tip, outer eye corners.
const NOSE_TIP: usize = 30;
const OUTER_EYES: [usize; 2] = [36, 45];
/// A plain skin albedo for scans without colour.
const SKIN: [f32; 3] = [0.78, 0.6, 0.5];
/// Held-out ICT identities are drawn with this seed (`scripts/build-model` uses 2).
const ICT_SEED: u64 = 1001;

/// Which faces: the photos and renderings `cases` makes.
#[derive(clap::Args, Clone, Debug)]
pub struct Faces {
    /// Folder with james.obj, james.jpg and james.ljson (../shared/data/menpo3d).
    #[arg(long)]
    pub menpo3d: PathBuf,
    /// A photo whose crops are the renderings' backgrounds (../shared/data/images/astronaut.png).
    #[arg(long)]
    pub background: PathBuf,
    /// The extracted ICT FaceKit (out/ict/ict_facekit); without it, no ICT faces.
    #[arg(long)]
    pub facekit: Option<PathBuf>,
    /// Held-out ICT identities rendered (0–100; the first also with an expression).
    #[arg(long, default_value_t = 5, value_parser = crate::flags::count(0, 100))]
    pub ict_faces: usize,
    /// Renderings of james (0–100).
    #[arg(long, default_value_t = 2, value_parser = crate::flags::count(0, 100))]
    pub james_renders: usize,
    /// Fit from the built-in landmarker's points through this model mapping
    /// (`facemorph landmark-mapping`: the 68 and the dense points, as `fit` does for a photo
    /// without landmarks) instead of the scan's landmarks projected.
    #[arg(long)]
    pub detected: Option<PathBuf>,
}

pub struct Case {
    pub name: String,
    /// A real photograph (not a rendering).
    pub real: bool,
    pub photo: RgbImage,
    /// iBUG ids "0"–"67", photo pixels.
    pub landmarks: Vec<(String, [f64; 2])>,
    /// Which of the scans `cases` returns.
    pub scan: usize,
    pub camera: Camera,
    pub yaw_deg: f64,
}

/// A scan to render: its mesh (mm, face towards +z, y up), per-vertex colours and landmarks.
struct Subject {
    name: String,
    mesh: TriangleMesh,
    colors: Vec<[f32; 3]>,
    landmarks: Vec<[f64; 3]>,
    /// Index into the scans.
    scan: usize,
}

/// The scans and the cases: james's two photos, his renderings and one of each held-out ICT
/// identity (when the FaceKit is given) over crops of the background.
pub fn cases(f: &Faces, seed: u64) -> Result<(Vec<Scan>, Vec<Case>)> {
    let background = crate::fit::batch::read_photo(&f.background)?;
    let j = james::load(&f.menpo3d)?;
    let mut scans = vec![Scan::new(&j.scan.mesh, &j.landmarks, NOSE_TIP)?];
    let mut out = vec![];
    for p in j.photos {
        out.push(Case {
            name: p.name,
            real: true,
            photo: p.image,
            landmarks: p.landmarks,
            scan: 0,
            camera: p.camera,
            yaw_deg: p.pose.yaw.to_degrees(),
        });
    }
    let mut subjects = vec![];
    if f.james_renders > 0 {
        subjects.push(james_subject(&j.scan, &j.landmarks));
    }
    if let Some(dir) = f.facekit.as_deref().filter(|_| f.ict_faces > 0) {
        let kit = ict::load(dir, ict::FACE_VERTICES)?;
        let drawn = ict::generate(
            &kit,
            &ict::GenOptions {
                n: f.ict_faces,
                seed: ICT_SEED,
                holes: 0,
                noise: 0.0,
                expressions_of: 1,
                expressions_each: 1,
            },
        )?;
        for s in drawn {
            let landmarks: Vec<[f64; 3]> = s.landmarks.iter().map(|l| l.point).collect();
            scans.push(Scan::new(&s.mesh, &landmarks, NOSE_TIP)?);
            let paint = crate::landmarks::paint::features(&s.mesh.positions, &|i| {
                landmarks.get(i).copied()
            });
            subjects.push(Subject {
                name: s.name,
                colors: paint.iter().map(|c| c.unwrap_or(SKIN)).collect(),
                mesh: s.mesh,
                landmarks,
                scan: scans.len() - 1,
            });
        }
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    for (k, s) in subjects.iter().enumerate() {
        let n = if k == 0 && f.james_renders > 0 {
            f.james_renders
        } else {
            1
        };
        for r in 0..n {
            let mut case = render(s, &background, &mut rng);
            if n > 1 {
                case.name = format!("{}-render{}", s.name, r + 1);
            }
            out.push(case);
        }
    }
    if let Some(path) = &f.detected {
        detect(&mut out, path)?;
    }
    Ok((scans, out))
}

/// Each case's landmarks from the landmarker through the mapping at `path`; a case whose face it
/// misses is an error naming the case (a benchmark that dropped it would flatter the detector).
fn detect(cases: &mut [Case], path: &Path) -> Result<()> {
    use crate::landmarker::{mapping::Mapping, pipeline};
    let mapping = Mapping::read(path)?;
    let nets = pipeline::Nets::load(&pipeline::default_dir())?;
    for c in cases {
        let faces = nets.faces(&c.photo)?;
        let face = faces.first().ok_or_else(|| {
            crate::error::Error::msg(format!("{}: the landmarker found no face", c.name))
        })?;
        c.landmarks =
            crate::fit::detected::fit_landmarks(&mapping, &face.points, c.photo.dimensions());
    }
    Ok(())
}

/// james coloured from his texture (the texel at each vertex).
fn james_subject(scan: &TexturedMesh, landmarks: &[[f64; 3]]) -> Subject {
    let mut colors = vec![SKIN; scan.mesh.positions.len()];
    for (t, tri) in scan.mesh.triangles.iter().enumerate() {
        for (corner, &v) in tri.iter().enumerate() {
            let bary = std::array::from_fn(|c| if c == corner { 1.0 } else { 0.0 });
            if let Some(c) = scan.texture_color(t as u32, bary) {
                colors[v as usize] = c;
            }
        }
    }
    Subject {
        name: "james".into(),
        mesh: scan.mesh.clone(),
        colors,
        landmarks: landmarks.to_vec(),
        scan: 0,
    }
}

/// The subject under a random pose, light and lens (a field of view from a phone's to a
/// portrait lens's), its face about half the picture's height, landmarks with 1 px of noise.
fn render(s: &Subject, background: &RgbImage, rng: &mut impl Rng) -> Case {
    let size = 512u32;
    let back = super::fit::background_crop(background, size, rng);
    let centre: [f64; 3] = std::array::from_fn(|a| {
        s.landmarks.iter().map(|p| p[a]).sum::<f64>() / s.landmarks.len() as f64
    });
    let positions: Vec<f32> = s
        .mesh
        .positions
        .iter()
        .flat_map(|p| [0, 1, 2].map(|a| (p[a] - centre[a]) as f32))
        .collect();
    let morphable = Arc::new(Morphable {
        triangles: s.mesh.triangles.clone(),
        positions: Basis::constant(positions),
        colors: Basis::constant(s.colors.iter().flatten().copied().collect()),
    });
    let mut scene = Scene::new(size, size);
    let focal = size as f64 * rng.random_range(1f64.ln()..6f64.ln()).exp();
    scene.camera = Camera::from_pixels(size, size, focal, [0.5 * size as f64; 2]);
    scene.pose.yaw = rng.random_range(-45f64..45.0).to_radians();
    scene.pose.pitch = rng.random_range(-12f64..12.0).to_radians();
    scene.pose.roll = rng.random_range(-8f64..8.0).to_radians();
    let distance = focal * 200.0 / (0.5 * size as f64);
    scene.pose.translation = [
        rng.random_range(-10.0..10.0),
        rng.random_range(-10.0..10.0),
        -distance,
    ];
    scene.light = crate::render::sh_light::ShLight::random(rng);
    let mut cpu = CpuRenderer::new(
        morphable,
        Arc::new(Target::new(&back)),
        PixelModel::default(),
    );
    let photo = cpu.buffers(&scene, &[], &[]).over(&back, 1.0);
    let landmarks = s
        .landmarks
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let x = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
            let (q, _) = scene.camera.project(scene.pose.apply(x))?;
            let n = [0, 1].map(|_| super::fit::gauss(rng));
            Some((
                i.to_string(),
                [q[0] + n[0], q[1] + n[1]].map(|v| v.clamp(0.0, size as f64)),
            ))
        })
        .collect();
    Case {
        name: s.name.clone(),
        real: false,
        photo,
        landmarks,
        scan: s.scan,
        camera: scene.camera,
        yaw_deg: scene.pose.yaw.to_degrees(),
    }
}

/// What no photo fit decides, per scan: the model's mean and its reference unfitted, and the
/// model fitted to the scan itself.
#[derive(Clone, Debug)]
pub struct Baselines {
    pub mean: ScanError,
    pub reference: ScanError,
    pub floor: ScanError,
}

/// One case's figures.
#[derive(Clone, Debug)]
pub struct Row {
    pub name: String,
    pub real: bool,
    pub yaw_deg: f64,
    pub baselines: Baselines,
    /// Landmark fit, full fit.
    pub fits: Vec<ScanError>,
    /// Mean 2-D landmark error of each fit, % of the given outer-eye-corner distance.
    pub landmarks_pct: Vec<f64>,
    /// Fitted / true focal length of each fit.
    pub focal_ratio: Vec<f64>,
    pub secs: Vec<f64>,
}

/// The model's faces as the error measures them: a mesh and its landmarks in iBUG order.
struct Measure<'a> {
    model: &'a FitModel,
    /// Index into the model's landmarks of iBUG id "0", "1", … "67".
    order: Vec<usize>,
}

impl<'a> Measure<'a> {
    /// An error when the model lacks one of the iBUG landmarks.
    fn new(model: &'a FitModel) -> Result<Self> {
        let order = (0..68)
            .map(|i| {
                model
                    .momo
                    .landmarks
                    .iter()
                    .position(|l| l.id == i.to_string())
                    .ok_or_else(|| Error::msg(format!("the model has no iBUG landmark '{i}'")))
            })
            .collect::<Result<_>>()?;
        Ok(Measure { model, order })
    }

    /// `mesh` (in the model's topology) with its iBUG landmarks.
    fn with_landmarks(&self, mesh: TriangleMesh) -> (TriangleMesh, Vec<[f64; 3]>) {
        let v = &self.model.model_landmark_vertices;
        let lm = self
            .order
            .iter()
            .map(|&i| mesh.positions[v[i] as usize])
            .collect();
        (mesh, lm)
    }

    /// The model's face for shape and expression coefficients.
    fn face(&self, shape: &[f64], expression: &[f64]) -> (TriangleMesh, Vec<[f64; 3]>) {
        self.with_landmarks(self.model.momo.instance(shape, expression, &[]))
    }

    fn error(&self, scan: &Scan, (mesh, lm): (TriangleMesh, Vec<[f64; 3]>)) -> Result<ScanError> {
        scan.error(&mesh, &lm)
    }

    fn baselines(&self, scan: &Scan) -> Result<Baselines> {
        let reference = self.with_landmarks(self.model.momo.reference.clone());
        Ok(Baselines {
            mean: self.error(scan, self.face(&[], &[]))?,
            reference: self.error(scan, reference)?,
            floor: self.floor(scan)?,
        })
    }

    /// The model's own best for a scan: shape and expression fitted to the scan in 3-D
    /// (closest points, each round a least-squares solve for the coefficients under a weak
    /// prior, then the alignment again), measured as a fit is. What no photo fit can beat.
    fn floor(&self, scan: &Scan) -> Result<ScanError> {
        let model = self.model;
        let basis = &model.full.positions;
        let k = basis.rank();
        let (ns, ne) = (model.shape_rank, model.expression_rank);
        let face_of = |a: &[f64]| self.face(&a[..ns], &a[ns..ns + ne]);
        let mut alpha = vec![0.0; k];
        for _ in 0..8 {
            let (mesh, lm) = face_of(&alpha);
            let (t, _) = scan.align(&mesh, &lm)?;
            let surface = crate::closest_point::SurfaceIndex::new(&mesh)?;
            let moved: Vec<[f64; 3]> = scan
                .points()
                .iter()
                .map(|p| crate::similarity::apply(&t, *p))
                .collect();
            // One row per coordinate of each scan point with its closest point inside the
            // surface: the coefficients' columns there, and the point less the mean.
            let hits: Vec<_> = moved
                .iter()
                .zip(surface.closest_all(&moved))
                .filter(|(_, h)| !h.on_boundary && h.triangle != u32::MAX)
                .collect();
            let at = |i: usize, f: &dyn Fn(usize) -> f64| {
                let (_, h) = &hits[i / 3];
                let tri = mesh.triangles[h.triangle as usize];
                (0..3)
                    .map(|c| h.bary[c] * f(3 * tri[c] as usize + i % 3))
                    .sum::<f64>()
            };
            let a = faer::Mat::<f64>::from_fn(3 * hits.len(), k, |i, j| {
                at(i, &|x| basis.column(j)[x] as f64)
            });
            let b = faer::Mat::<f64>::from_fn(3 * hits.len(), 1, |i, _| {
                hits[i / 3].0[i % 3] - at(i, &|x| basis.mean[x] as f64)
            });
            // A weak prior (1 mm² of noise per coordinate): the scan decides.
            let mut ata = a.transpose() * &a;
            for j in 0..k {
                ata[(j, j)] += 1.0;
            }
            let chol = ata
                .llt(faer::Side::Lower)
                .map_err(|e| Error::msg(format!("the model's floor: {e:?}")))?;
            let x = faer::linalg::solvers::Solve::solve(&chol, &(a.transpose() * &b));
            alpha = (0..k).map(|i| x[(i, 0)]).collect();
        }
        self.error(scan, face_of(&alpha))
    }
}

/// Fits one case: the landmark fit, then (with image steps) the full fit.
fn run_case(
    measure: &Measure,
    case: &Case,
    scan: &Scan,
    baselines: &Baselines,
    o: &Options,
) -> Result<Row> {
    let mut row = Row {
        name: case.name.clone(),
        real: case.real,
        yaw_deg: case.yaw_deg,
        baselines: baselines.clone(),
        fits: vec![],
        landmarks_pct: vec![],
        focal_ratio: vec![],
        secs: vec![],
    };
    let eyes = {
        let p = |i: usize| {
            let id = i.to_string();
            case.landmarks.iter().find(|(l, _)| *l == id).map(|l| l.1)
        };
        match (p(OUTER_EYES[0]), p(OUTER_EYES[1])) {
            (Some(a), Some(b)) => (a[0] - b[0]).hypot(a[1] - b[1]),
            _ => f64::NAN,
        }
    };
    let steps = if o.image_steps > 0 {
        vec![0, o.image_steps]
    } else {
        vec![0]
    };
    let here = Path::new(&case.name);
    for image_steps in steps {
        let opts = Options {
            image_steps,
            ..o.clone()
        };
        let t = Instant::now();
        let fit = run::fit(
            measure.model,
            &case.photo,
            here,
            &case.landmarks,
            here,
            &opts,
            &crate::fit::chain::Quiet,
        )?;
        row.secs.push(t.elapsed().as_secs_f64());
        let p = &fit.details.parameters;
        row.fits
            .push(measure.error(scan, measure.face(&p.shape, &p.expression))?);
        row.landmarks_pct
            .push(100.0 * fit.details.landmark_error_px / eyes);
        row.focal_ratio
            .push(fit.details.photo_camera.focal_px() / case.camera.focal_px());
    }
    Ok(row)
}

fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, (var / n).sqrt())
}

/// `bench fit-scans` as a table, with the counts the acceptance asks for.
pub fn report(
    model_path: &Path,
    faces: &Faces,
    settings: &crate::fit::settings::Settings,
    out: &mut dyn FnMut(String),
) -> Result<()> {
    settings.check()?;
    let mut o = settings.options(None);
    if let Some(p) = &faces.detected {
        o.dense = Some(std::sync::Arc::new(
            crate::landmarker::mapping::Mapping::read(p)?,
        ));
    }
    let model = crate::fit::batch::load_model(model_path, settings.fitting_vertices)?;
    let (scans, cases) = cases(faces, settings.seed)?;
    let measure = Measure::new(&model)?;
    let baselines = scans
        .iter()
        .map(|s| measure.baselines(s))
        .collect::<Result<Vec<_>>>()?;
    out(format!("machine: {}", super::machine()));
    out(format!(
        "model {}: shape {} + expression {} components; {} landmark steps, {} image steps",
        model_path.display(),
        model.shape_rank,
        model.expression_rank,
        o.landmark_steps,
        o.image_steps
    ));
    out("3-D error: median scan-to-mesh distance (mm) after landmark similarity + ICP with scale, scan points within 95 mm of the nose tip".into());
    out(format!(
        "{:<22} {:>6} {:>6} {:>6} {:>6} {:>14} {:>13} {:>13} {:>11}",
        "face",
        "yaw",
        "mean",
        "ref.",
        "floor",
        "fit lm / full",
        "2-D (% eyes)",
        "focal ratio",
        "time (s)"
    ));
    let mut rows = vec![];
    for case in &cases {
        let r = run_case(&measure, case, &scans[case.scan], &baselines[case.scan], &o)?;
        let pair = |v: Vec<String>| v.join(" / ");
        out(format!(
            "{:<22} {:>6.1} {:>6.3} {:>6.3} {:>6.3} {:>14} {:>13} {:>13} {:>11}",
            format!("{}{}", r.name, if r.real { " (photo)" } else { "" }),
            r.yaw_deg,
            r.baselines.mean.median_mm,
            r.baselines.reference.median_mm,
            r.baselines.floor.median_mm,
            pair(
                r.fits
                    .iter()
                    .map(|e| format!("{:.3}", e.median_mm))
                    .collect()
            ),
            pair(r.landmarks_pct.iter().map(|e| format!("{e:.2}")).collect()),
            pair(r.focal_ratio.iter().map(|e| format!("{e:.2}")).collect()),
            pair(r.secs.iter().map(|e| format!("{e:.1}")).collect()),
        ));
        rows.push(r);
    }
    let last = |r: &Row| r.fits.last().map_or(f64::NAN, |e| e.median_mm);
    let col = |f: &dyn Fn(&Row) -> f64| mean_se(&rows.iter().map(f).collect::<Vec<_>>());
    let show = |(m, s): (f64, f64)| format!("{m:.3} ± {s:.3}");
    out(format!(
        "mean ± standard error over {} faces (mm): model mean {}, reference {}, the model fitted to the scan {}, landmark fit {}, full fit {}",
        rows.len(),
        show(col(&|r| r.baselines.mean.median_mm)),
        show(col(&|r| r.baselines.reference.median_mm)),
        show(col(&|r| r.baselines.floor.median_mm)),
        show(col(&|r| r.fits[0].median_mm)),
        show(col(&last)),
    ));
    let count = |f: &dyn Fn(&Row) -> bool| rows.iter().filter(|r| f(r)).count();
    out(format!(
        "the fit is closer to the scan than the model mean on {} of {} faces, than the landmark fit on {}, than the reference on {}",
        count(&|r| last(r) < r.baselines.mean.median_mm),
        rows.len(),
        count(&|r| last(r) < r.fits[0].median_mm),
        count(&|r| last(r) < r.baselines.reference.median_mm),
    ));
    out(format!(
        "mean scan-to-mesh distance, model mean / fit: {:.3} / {:.3} mm",
        col(&|r| r.baselines.mean.mean_mm).0,
        col(&|r| r.fits.last().map_or(f64::NAN, |e| e.mean_mm)).0
    ));
    Ok(())
}
