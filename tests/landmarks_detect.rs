//! `facemorph landmarks` and the photo reading under it, on real photos: MediaPipe's face
//! detector and 468-point face mesh (`facemorph::landmarker`) on the astronaut of
//! ../shared/data (those parts skip without it), and the awkward photos users have: grey,
//! tiny, large, EXIF-rotated, with alpha, without a face; a folder run as a batch with resume;
//! bad input refused in one line naming the file.
//!
//! The networks come from scripts/fetch-landmarker (scripts/test runs it); without them these
//! tests fail saying so.

mod common;

use common::cli::{facemorph, refused, s, state, text};
use facemorph::landmarker::batch::Record;
use facemorph::landmarker::mapping::{Combination, Mapping};
use facemorph::landmarker::pipeline::{Face, Nets, DETECTOR_FILE, MESH_FILE};
use image::{DynamicImage, Rgb, RgbImage, Rgba};
use std::path::{Path, PathBuf};
use std::process::Output;

const MODELS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/mediapipe");

/// data/mediapipe, with both networks (the test fails, saying how to get them, without).
fn nets_dir() -> PathBuf {
    for f in [DETECTOR_FILE, MESH_FILE] {
        let p = Path::new(MODELS).join(f);
        assert!(
            p.is_file(),
            "{} is missing: run scripts/fetch-landmarker (scripts/test does)",
            p.display()
        );
    }
    PathBuf::from(MODELS)
}

fn nets() -> Nets {
    Nets::load(&nets_dir()).unwrap()
}

fn astronaut() -> Option<RgbImage> {
    let p = common::shared_file("images/astronaut.png")?;
    Some(image::open(p).unwrap().to_rgb8())
}

/// `facemorph landmarks ARGS --nets data/mediapipe`.
fn landmarks(args: &[&str]) -> Output {
    let mut c = facemorph();
    c.arg("landmarks")
        .args(args)
        .args(["--nets", &s(&nets_dir())]);
    c.output().expect("run facemorph")
}

#[track_caller]
fn ok(o: &Output) -> String {
    let err = text(&o.stderr);
    assert!(o.status.success(), "failed: {err}{}", text(&o.stdout));
    text(&o.stdout) + &err
}

fn save(img: &DynamicImage, path: &Path) -> PathBuf {
    img.save(path).unwrap();
    path.to_path_buf()
}

fn record(path: &Path) -> Record {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Mean and largest distance between two point sets (x, y).
fn distance(a: &[[f32; 3]], b: &[[f32; 3]]) -> (f32, f32) {
    assert_eq!(a.len(), b.len());
    let d: Vec<f32> = a
        .iter()
        .zip(b)
        .map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
        .collect();
    (
        d.iter().sum::<f32>() / d.len() as f32,
        d.iter().cloned().fold(0.0, f32::max),
    )
}

fn scaled(points: &[[f32; 3]], k: f32) -> Vec<[f32; 3]> {
    points
        .iter()
        .map(|p| [p[0] * k, p[1] * k, p[2] * k])
        .collect()
}

/// The one face of `img`.
#[track_caller]
fn one_face(nets: &Nets, img: &RgbImage, what: &str) -> Face {
    let faces = nets.faces(img).unwrap();
    assert_eq!(faces.len(), 1, "{what}: {} faces", faces.len());
    assert_eq!(faces[0].points.len(), 468, "{what}");
    faces[0].clone()
}

/// A mapping whose landmark k is the mean of MediaPipe points 2k and 2k + 1.
fn test_mapping(path: &Path) {
    Mapping {
        model: "test".into(),
        model_sha256: None,
        renderings: 0,
        points: vec![None; 468],
        ibug: (0..68)
            .map(|k| Combination {
                id: k.to_string(),
                terms: vec![(2 * k, 0.5), (2 * k + 1, 0.5)],
            })
            .collect(),
    }
    .write(path)
    .unwrap();
}

/// `jpeg` with an APP1 Exif segment carrying only `Orientation = value`, put right after SOI.
fn with_exif_orientation(jpeg: &[u8], value: u16) -> Vec<u8> {
    assert_eq!(&jpeg[..2], &[0xFF, 0xD8], "not a JPEG");
    // TIFF header (big-endian), one IFD with one entry: tag 0x0112, SHORT, count 1.
    let mut tiff = vec![b'M', b'M', 0, 42, 0, 0, 0, 8, 0, 1];
    tiff.extend([0x01, 0x12, 0, 3, 0, 0, 0, 1]);
    tiff.extend(value.to_be_bytes());
    tiff.extend([0, 0, 0, 0, 0, 0]);
    let mut body = b"Exif\0\0".to_vec();
    body.extend(tiff);
    let mut out = jpeg[..2].to_vec();
    out.extend([0xFF, 0xE1]);
    out.extend(((body.len() + 2) as u16).to_be_bytes());
    out.extend(body);
    out.extend(&jpeg[2..]);
    out
}

fn jpeg_bytes(img: &RgbImage) -> Vec<u8> {
    let mut bytes = vec![];
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, 95)
        .encode_image(img)
        .unwrap();
    bytes
}

/// The astronaut: one face, its 468 points in the landmarker's crop and on the face (the
/// automatic dlib points of ../shared/data agree at the eye corners, nose tip and mouth corners),
/// the outputs of the command, the same bytes on a second run, and the .pts in 1-based pixels.
#[test]
fn the_astronaut_has_one_face_and_the_outputs_say_where() {
    let nets = nets();
    let Some(img) = astronaut() else { return };
    let t = std::time::Instant::now();
    let face = one_face(&nets, &img, "astronaut");
    eprintln!("astronaut: one face in {:.3} s", t.elapsed().as_secs_f64());
    assert!(
        face.detection.score > 0.8 && face.presence > 0.9,
        "{face:?}"
    );
    let b = face.detection.bbox;
    // Every point inside the crop the net saw, and the points' extent on the detector's box.
    for p in &face.points {
        let [a, c] = face.rect.from_photo([p[0], p[1]]);
        assert!(
            a.abs() <= face.rect.size[0] / 2.0 && c.abs() <= face.rect.size[1] / 2.0,
            "{p:?} outside {:?}",
            face.rect
        );
    }
    let inside = face
        .points
        .iter()
        .filter(|p| {
            p[0] >= b.xmin && p[0] <= b.xmax && p[1] >= b.ymin - 0.2 * b.height() && p[1] <= b.ymax
        })
        .count();
    assert!(
        inside >= 460,
        "{inside} of 468 points in the box {b:?} (raised by a fifth for the forehead)"
    );
    let dlib =
        facemorph::landmarks::read_2d(&common::shared_file("images/astronaut_dlib68.pts").unwrap())
            .unwrap();
    // (dlib's iBUG index, MediaPipe's index): eye outer corners, nose tip, mouth corners.
    for (i, m) in [(36, 33), (45, 263), (30, 1), (48, 61), (54, 291)] {
        let (q, p) = (dlib[i].1, face.points[m]);
        let d = ((q[0] - p[0] as f64).powi(2) + (q[1] - p[1] as f64).powi(2)).sqrt();
        eprintln!("iBUG {i} / MediaPipe {m}: {d:.1} px apart");
        assert!(d < 8.0, "iBUG {i} at {q:?}, MediaPipe {m} at {p:?}");
    }

    let d = tempfile::tempdir().unwrap();
    let photo = d.path().join("astro.png");
    std::fs::copy(common::shared_file("images/astronaut.png").unwrap(), &photo).unwrap();
    let map = d.path().join("map.json");
    test_mapping(&map);
    let (out1, out2) = (d.path().join("out1"), d.path().join("out2"));
    for out in [&out1, &out2] {
        let t = std::time::Instant::now();
        ok(&landmarks(&[
            &s(&photo),
            "-o",
            &s(out),
            "--mapping",
            &s(&map),
        ]));
        eprintln!("facemorph landmarks: {:.2} s", t.elapsed().as_secs_f64());
    }
    for f in ["astro.json", "astro.pts", "astro.png"] {
        let (a, b) = (
            std::fs::read(out1.join(f)).unwrap(),
            std::fs::read(out2.join(f)).unwrap(),
        );
        assert!(a == b, "{f} differs between two runs");
    }
    let r = record(&out1.join("astro.json"));
    assert_eq!(
        r.points, face.points,
        "the command's points are the library's"
    );
    assert_eq!((r.face, r.faces, r.faces_found), (1, 1, 1));
    assert_eq!(r.photo_size, [512, 512]);
    assert_eq!(r.nets.len(), 2);
    assert!(r.nets.iter().all(|n| n.sha256.len() == 64));
    let ibug = r.ibug.clone().unwrap();
    let pts = facemorph::landmarks::read_2d(&out1.join("astro.pts")).unwrap();
    assert_eq!(pts.len(), 68);
    for (k, (id, q)) in pts.iter().enumerate() {
        let (a, b) = (face.points[2 * k], face.points[2 * k + 1]);
        let mean = [
            (a[0] as f64 + b[0] as f64) / 2.0,
            (a[1] as f64 + b[1] as f64) / 2.0,
        ];
        assert_eq!(id, &k.to_string());
        assert_eq!(ibug[k].point, mean, "JSON: continuous pixels");
        // Written 1-based (300-W), read back as the continuous pixels they were.
        assert!(
            (q[0] - mean[0]).abs() < 1e-9 && (q[1] - mean[1]).abs() < 1e-9,
            "{k}: {q:?} vs {mean:?}"
        );
    }
    let pic = image::open(out1.join("astro.png")).unwrap().to_rgb8();
    assert_eq!(pic.dimensions(), (512, 512));
    // The box's top edge is drawn in yellow.
    let (x, y) = (((b.xmin + b.xmax) / 2.0) as u32, b.ymin.floor() as u32);
    assert_eq!(pic.get_pixel(x, y).0, [255, 220, 0]);
}

/// Grey, tiny, large, EXIF-rotated and transparent photos: each is read upright as RGB and its
/// face found where the plain photo's is.
#[test]
fn awkward_photos_find_the_same_face() {
    let nets = nets();
    let Some(img) = astronaut() else { return };
    let base = one_face(&nets, &img, "astronaut").points;
    let d = tempfile::tempdir().unwrap();
    let read = |p: &Path| facemorph::photo::read(p).unwrap();

    // Grey (L8): three equal channels.
    let grey = DynamicImage::ImageRgb8(img.clone()).to_luma8();
    let p = save(&DynamicImage::ImageLuma8(grey), &d.path().join("grey.png"));
    let g = read(&p);
    assert!(g.pixels().all(|q| q[0] == q[1] && q[1] == q[2]));
    let (mean, max) = distance(&one_face(&nets, &g, "grey").points, &base);
    eprintln!("grey: {mean:.2} px mean, {max:.2} px largest from the colour photo's points");
    assert!(mean < 3.0 && max < 10.0, "grey: {mean} {max}");

    // Tiny (150 px): the points, scaled back, near the full photo's.
    let tiny = image::imageops::resize(&img, 150, 150, image::imageops::FilterType::Triangle);
    let p = save(&DynamicImage::ImageRgb8(tiny), &d.path().join("tiny.png"));
    let f = one_face(&nets, &read(&p), "tiny");
    let (mean, max) = distance(&scaled(&f.points, 512.0 / 150.0), &base);
    eprintln!("tiny: {mean:.2} px mean, {max:.2} px largest (at 512 px)");
    assert!(mean < 6.0 && max < 20.0, "tiny: {mean} {max}");

    // Large (4096 px).
    let large = image::imageops::resize(&img, 4096, 4096, image::imageops::FilterType::Triangle);
    let p = save(&DynamicImage::ImageRgb8(large), &d.path().join("large.png"));
    let t = std::time::Instant::now();
    let large = read(&p);
    let f = one_face(&nets, &large, "large");
    eprintln!(
        "large: read and landmarked in {:.2} s",
        t.elapsed().as_secs_f64()
    );
    let (mean, max) = distance(&scaled(&f.points, 512.0 / 4096.0), &base);
    eprintln!("large: {mean:.2} px mean, {max:.2} px largest (at 512 px)");
    assert!(mean < 3.0 && max < 10.0, "large: {mean} {max}");

    // EXIF orientation 6: stored turned a quarter left, shown upright. A portrait crop, so that
    // the turn shows in the size too.
    let upright = image::imageops::crop_imm(&img, 56, 0, 400, 512).to_image();
    let stored = image::imageops::rotate270(&upright);
    let p = d.path().join("phone.jpg");
    std::fs::write(&p, with_exif_orientation(&jpeg_bytes(&stored), 6)).unwrap();
    assert_eq!(image::open(&p).unwrap().width(), 512, "stored sideways");
    let (shown, o) = facemorph::photo::read_oriented(&p).unwrap();
    assert_eq!(o, image::metadata::Orientation::Rotate90);
    assert_eq!(shown.dimensions(), (400, 512));
    let rotated = one_face(&nets, &shown, "EXIF-rotated").points;
    let plain = one_face(&nets, &upright, "upright crop").points;
    let (mean, max) = distance(&rotated, &plain);
    eprintln!("EXIF-rotated: {mean:.2} px mean, {max:.2} px largest from the upright photo's");
    assert!(mean < 2.0 && max < 6.0, "EXIF: {mean} {max}");
    // fit reads photos the same way.
    assert_eq!(
        facemorph::fit::batch::read_photo(&p).unwrap().dimensions(),
        (400, 512)
    );

    // RGBA: the face opaque, the lower part transparent with colour underneath: white.
    let mut rgba = DynamicImage::ImageRgb8(img.clone()).to_rgba8();
    for y in 400..512 {
        for x in 0..512 {
            rgba.put_pixel(x, y, Rgba([255, 0, 255, 0]));
        }
    }
    let p = save(
        &DynamicImage::ImageRgba8(rgba),
        &d.path().join("cutout.png"),
    );
    let c = read(&p);
    assert_eq!(c.get_pixel(10, 500).0, [255, 255, 255]);
    assert_eq!(c.get_pixel(10, 10), img.get_pixel(10, 10));
    let (mean, max) = distance(&one_face(&nets, &c, "RGBA").points, &base);
    eprintln!("RGBA: {mean:.2} px mean, {max:.2} px largest");
    assert!(mean < 2.0 && max < 6.0, "RGBA: {mean} {max}");

    // The command on them: one face each, the orientation recorded.
    let out = d.path().join("out");
    let phone = d.path().join("phone.jpg");
    ok(&landmarks(&[&s(&phone), "-o", &s(&out)]));
    let r = record(&out.join("phone.json"));
    assert_eq!(
        (r.photo_size, r.exif_orientation.as_str()),
        ([400, 512], "Rotate90")
    );
    assert_eq!(r.points, rotated);
}

/// No face: one line naming the photo, nothing written; in a batch the photo is skipped with
/// its reason, the others are written, the summary says so (exit 1), and --resume keeps the
/// written ones and tries the faceless one again. Several faces: the largest, or all.
#[test]
fn faceless_photos_and_batches() {
    let d = tempfile::tempdir().unwrap();
    let grey = save(
        &DynamicImage::ImageRgb8(RgbImage::from_pixel(320, 240, Rgb([128, 128, 128]))),
        &d.path().join("grey.png"),
    );
    let out = d.path().join("out");
    let line = refused(
        &[
            "landmarks",
            &s(&grey),
            "-o",
            &s(&out),
            "--nets",
            &s(&nets_dir()),
        ],
        Some(1),
        &[&s(&grey), "no face found"],
        &[],
    );
    assert!(!line.contains('\n'));
    assert!(
        !out.exists(),
        "nothing is written for a photo without a face"
    );
    assert!(nets()
        .faces(&RgbImage::from_pixel(320, 240, Rgb([128, 128, 128])))
        .unwrap()
        .is_empty());

    let Some(img) = astronaut() else { return };
    let nets = nets();
    // The astronaut's background: the flag and the shuttle.
    let background = image::imageops::crop_imm(&img, 330, 0, 182, 300).to_image();
    assert!(
        nets.faces(&background).unwrap().is_empty(),
        "a face in the background crop"
    );

    let photos = d.path().join("photos");
    std::fs::create_dir(&photos).unwrap();
    std::fs::copy(
        common::shared_file("images/astronaut.png").unwrap(),
        photos.join("a.png"),
    )
    .unwrap();
    save(&DynamicImage::ImageRgb8(background), &photos.join("b.JPG"));
    std::fs::write(photos.join("notes.txt"), "not a photo, not looked at").unwrap();
    let map = d.path().join("map.json");
    test_mapping(&map);
    let out = d.path().join("batch");
    let o = landmarks(&[&s(&photos), "-o", &s(&out), "--mapping", &s(&map)]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let b = photos.join("b.JPG");
    assert!(
        err.contains(&format!("skipped: {}: no face found", b.display())),
        "{err}"
    );
    let last = err.lines().last().unwrap();
    assert!(
        last.starts_with("error: 1 of 2 photos have no landmarks: 1 without a face"),
        "{last}"
    );
    assert!(last.contains("1 written"), "{last}");
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    assert_eq!(names, ["a.json", "a.png", "a.pts", "facemorph-folder.json"]);
    let written = std::fs::read(out.join("a.json")).unwrap();

    // Resume: a is kept, b tried again.
    let o = landmarks(&[
        &s(&photos),
        "-o",
        &s(&out),
        "--mapping",
        &s(&map),
        "--resume",
    ]);
    let all = text(&o.stdout) + &text(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(all.contains("a.png: kept"), "{all}");
    assert!(all.contains("b.JPG: no face found"), "{all}");
    // A truncated picture is made again; without the mapping now, a.pts goes with it.
    std::fs::write(out.join("a.png"), b"cut").unwrap();
    let o = landmarks(&[
        &s(&photos),
        "-o",
        &s(&out),
        "--mapping",
        &s(&map),
        "--resume",
    ]);
    let all = text(&o.stdout) + &text(&o.stderr);
    assert!(!all.contains("a.png: kept"), "{all}");
    assert!(
        all.contains("a.png: 3 bytes") || all.contains("not as facemorph wrote it"),
        "{all}"
    );
    // The truncated file was not facemorph's any more: it is left, and the photo fails.
    assert_eq!(std::fs::read(out.join("a.png")).unwrap(), b"cut");
    std::fs::remove_file(out.join("a.png")).unwrap();
    let o = landmarks(&[&s(&photos), "-o", &s(&out), "--resume"]);
    let all = text(&o.stdout) + &text(&o.stderr);
    assert!(all.contains("made with a mapping, none given now"), "{all}");
    assert!(
        out.join("a.png").exists() && !out.join("a.pts").exists(),
        "{all}"
    );
    assert_ne!(std::fs::read(out.join("a.json")).unwrap(), written);
    // Shards: 1/2 is b alone.
    let o = landmarks(&[&s(&photos), "-o", &s(&out), "--shard", "1/2"]);
    assert!(text(&o.stderr).contains("b.JPG: no face found") && !text(&o.stdout).contains("a.png"));

    // a.png now shows no face: its earlier landmarks go, saying so.
    std::fs::copy(&grey, photos.join("a.png")).unwrap();
    let o = landmarks(&[&s(&photos), "-o", &s(&out)]);
    assert!(
        text(&o.stderr).contains("earlier landmarks"),
        "{}",
        text(&o.stderr)
    );
    assert!(!out.join("a.json").exists() && !out.join("a.png").exists());

    // Two faces: the astronaut's head twice, the second smaller.
    let head = image::imageops::crop_imm(&img, 120, 20, 220, 220).to_image();
    let small = image::imageops::resize(&head, 160, 160, image::imageops::FilterType::Triangle);
    let mut two = RgbImage::from_pixel(420, 240, Rgb([200, 200, 200]));
    image::imageops::overlay(&mut two, &small, 10, 40);
    image::imageops::overlay(&mut two, &head, 190, 10);
    let group = d.path().join("group");
    std::fs::create_dir(&group).unwrap();
    let p = save(&DynamicImage::ImageRgb8(two), &group.join("pair.png"));
    let faces = nets.faces(&image::open(&p).unwrap().to_rgb8()).unwrap();
    assert_eq!(faces.len(), 2, "two heads");
    let out = d.path().join("pair");
    let all = ok(&landmarks(&[&s(&p), "-o", &s(&out)]));
    assert!(all.contains("2 found, the largest kept"), "{all}");
    assert_eq!(record(&out.join("pair.json")).points, faces[0].points);
    assert!(faces[0].detection.bbox.area() > faces[1].detection.bbox.area());
    assert!(
        faces[0].points[1][0] > 190.0,
        "the larger head is on the right"
    );
    ok(&landmarks(&[&s(&p), "-o", &s(&out), "--all-faces"]));
    for k in [1, 2] {
        let r = record(&out.join(format!("pair-{k}.json")));
        assert_eq!((r.face, r.faces, r.faces_found), (k, 2, 2));
        assert_eq!(r.points, faces[k - 1].points);
        assert!(out.join(format!("pair-{k}.png")).exists());
    }
    assert!(
        !out.join("pair.json").exists() && !out.join("pair.png").exists(),
        "the one-face outputs of the earlier run go"
    );
}

/// Bad input: one line naming the file, exit non-zero, no panic, nothing written; files that
/// are not facemorph's are never replaced.
#[test]
fn bad_input_is_one_line_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let nets = s(&nets_dir());
    let fake = d.path().join("fake.png");
    std::fs::write(&fake, "hello, I am text\n").unwrap();
    refused(
        &["landmarks", &s(&fake), "-o", &s(&out), "--nets", &nets],
        Some(1),
        &[&s(&fake), "not an image"],
        &[&out],
    );
    let gone = d.path().join("gone.jpg");
    refused(
        &["landmarks", &s(&gone), "-o", &s(&out), "--nets", &nets],
        Some(1),
        &[&s(&gone), "No such file"],
        &[&out],
    );
    // --nets: no such folder, a folder without the networks, a network file that is no TFLite.
    let photo = save(
        &DynamicImage::ImageRgb8(RgbImage::from_pixel(64, 64, Rgb([1, 2, 3]))),
        &d.path().join("p.png"),
    );
    let nowhere = d.path().join("nowhere");
    refused(
        &[
            "landmarks",
            &s(&photo),
            "-o",
            &s(&out),
            "--nets",
            &s(&nowhere),
        ],
        Some(1),
        &[&s(&nowhere), "no such folder"],
        &[&out],
    );
    let empty = d.path().join("empty-nets");
    std::fs::create_dir(&empty).unwrap();
    refused(
        &[
            "landmarks",
            &s(&photo),
            "-o",
            &s(&out),
            "--nets",
            &s(&empty),
        ],
        Some(1),
        &[&s(&empty.join(DETECTOR_FILE)), "scripts/fetch-landmarker"],
        &[&out],
    );
    let broken = d.path().join("broken-nets");
    std::fs::create_dir(&broken).unwrap();
    std::fs::copy(nets_dir().join(MESH_FILE), broken.join(MESH_FILE)).unwrap();
    std::fs::write(broken.join(DETECTOR_FILE), b"TFL3 but not really").unwrap();
    refused(
        &[
            "landmarks",
            &s(&photo),
            "-o",
            &s(&out),
            "--nets",
            &s(&broken),
        ],
        Some(1),
        &[&s(&broken.join(DETECTOR_FILE))],
        &[&out],
    );
    // A bad mapping.
    let map = d.path().join("map.json");
    std::fs::write(&map, "{\"model\": 3}").unwrap();
    refused(
        &[
            "landmarks",
            &s(&photo),
            "-o",
            &s(&out),
            "--nets",
            &nets,
            "--mapping",
            &s(&map),
        ],
        Some(1),
        &[&s(&map), "not a landmark mapping"],
        &[&out],
    );
    // An empty folder of photos; --shard of one photo.
    let none = d.path().join("none");
    std::fs::create_dir(&none).unwrap();
    refused(
        &["landmarks", &s(&none), "-o", &s(&out), "--nets", &nets],
        Some(1),
        &[&s(&none), "no photos"],
        &[&out],
    );
    refused(
        &[
            "landmarks",
            &s(&photo),
            "-o",
            &s(&out),
            "--nets",
            &nets,
            "--shard",
            "0/2",
        ],
        Some(2),
        &["--shard"],
        &[&out],
    );
    // An output folder of the user's, and one inside the photos.
    let mine = d.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("thesis.txt"), "years").unwrap();
    refused(
        &["landmarks", &s(&photo), "-o", &s(&mine), "--nets", &nets],
        Some(1),
        &[&s(&mine), "did not write"],
        &[&mine],
    );
    refused(
        &[
            "landmarks",
            &s(d.path()),
            "-o",
            &s(&d.path().join("out-inside")),
            "--nets",
            &nets,
        ],
        Some(1),
        &["lies inside the input"],
        &[&d.path().join("out-inside")],
    );

    // A folder facemorph filled with something else.
    let samples = d.path().join("samples");
    std::fs::create_dir(&samples).unwrap();
    std::fs::write(
        samples.join("facemorph-folder.json"),
        "{\"facemorph\": \"0.1.0\", \"kind\": \"samples\"}\n",
    )
    .unwrap();
    refused(
        &["landmarks", &s(&photo), "-o", &s(&samples), "--nets", &nets],
        Some(1),
        &[&s(&samples), "of samples, not of landmarks"],
        &[&samples],
    );

    // In facemorph's own folder, a file it did not write under an output's name, and a .pts
    // corrected by hand: neither is replaced.
    let Some(img) = astronaut() else { return };
    let a = save(&DynamicImage::ImageRgb8(img), &d.path().join("a.png"));
    let map = d.path().join("good-map.json");
    test_mapping(&map);
    let (a, o, m) = (s(&a), s(&out), s(&map));
    let args = ["landmarks", &a, "-o", &o, "--nets", &nets, "--mapping", &m];
    ok(&facemorph().args(args).output().unwrap());
    let pts = out.join("a.pts");
    // The first point moved by hand.
    let written = std::fs::read_to_string(&pts).unwrap();
    let mut lines: Vec<&str> = written.lines().collect();
    lines[3] = "250.5 120.25";
    let edited = lines.join("\n") + "\n";
    std::fs::write(&pts, &edited).unwrap();
    let before = state(&out);
    refused(
        &args,
        Some(1),
        &[&s(&pts), "not as facemorph wrote it"],
        &[&out],
    );
    assert_eq!(std::fs::read_to_string(&pts).unwrap(), edited);
    assert_eq!(state(&out), before);
    std::fs::remove_file(out.join("a.json")).unwrap();
    std::fs::write(out.join("a.json"), "{\"mine\": true}").unwrap();
    std::fs::remove_file(&pts).unwrap();
    refused(
        &args,
        Some(1),
        &[
            &s(&out.join("a.json")),
            "not a landmarks file facemorph wrote",
        ],
        &[&out],
    );
}
