//! Textured meshes: an OBJ's texture coordinates (`vt`, `f v/vt`), its materials' `map_Kd`
//! images (PNG or JPEG, from the `.mtl` files its `mtllib` lines name) and colour lookups on the
//! surface. Kept beside `TriangleMesh` rather than in it: only reading scans' colours needs them,
//! and every other mesh (references, registrations, models) would carry empty fields.
//!
//! Lookups follow OBJ's conventions: v runs up the image (row 0 is v = 1), coordinates outside
//! [0, 1] repeat, and texels are sampled bilinearly with texel centres at half-integers.

use super::TriangleMesh;
use crate::error::{Error, ErrorKind, Result};
use std::path::{Path, PathBuf};

/// An 8-bit RGB image (scans' textures are 8-bit; f32 would quadruple a 4k texture's memory).
#[derive(Clone, Debug)]
pub struct Texture {
    pub path: PathBuf,
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Texture {
    /// Reads a PNG or JPEG (told by its content, not its name).
    pub fn read(path: &Path) -> Result<Texture> {
        let io = |e: std::io::Error| {
            Error::file(
                path,
                Error::new(ErrorKind::Io, format!("cannot read the texture image: {e}")),
            )
        };
        let reader = image::ImageReader::open(path)
            .map_err(io)?
            .with_guessed_format()
            .map_err(io)?;
        let img = reader.decode().map_err(|e| {
            Error::file(
                path,
                super::one_line(&format!("cannot decode the texture image: {e}")),
            )
        })?;
        let rgb = img.to_rgb8();
        let (w, h) = rgb.dimensions();
        Texture::from_rgb8(path, w as usize, h as usize, rgb.into_raw())
    }

    /// A texture from `width × height` RGB bytes, row 0 at the top.
    pub fn from_rgb8(path: &Path, width: usize, height: usize, rgb: Vec<u8>) -> Result<Texture> {
        if width == 0 || height == 0 || rgb.len() != 3 * width * height {
            return Err(Error::file(
                path,
                format!(
                    "a {width} × {height} texture needs {} bytes, got {}",
                    3 * width * height,
                    rgb.len()
                ),
            ));
        }
        Ok(Texture {
            path: path.to_path_buf(),
            width,
            height,
            rgb,
        })
    }

    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The texture as an image (a copy of its pixels).
    pub fn to_image(&self) -> image::RgbImage {
        image::RgbImage::from_raw(self.width as u32, self.height as u32, self.rgb.clone())
            .expect("a texture holds width × height RGB pixels")
    }

    fn texel(&self, x: usize, y: usize) -> [f32; 3] {
        let k = 3 * (y * self.width + x);
        [self.rgb[k], self.rgb[k + 1], self.rgb[k + 2]].map(|c| c as f32 / 255.0)
    }

    /// The bilinear colour at OBJ texture coordinates `uv`, RGB in [0, 1].
    pub fn sample(&self, uv: [f64; 2]) -> [f32; 3] {
        // Repeat outside [0, 1] only: u = 1 is the image's right edge, not its left.
        let wrap = |t: f64| {
            if (0.0..=1.0).contains(&t) {
                t
            } else {
                t - t.floor()
            }
        };
        // Texel centres at (i + 0.5) / size; the flip puts v = 1 on row 0.
        let x = wrap(uv[0]) * self.width as f64 - 0.5;
        let y = (1.0 - wrap(uv[1])) * self.height as f64 - 0.5;
        let clamp = |i: f64, n: usize| (i.max(0.0) as usize).min(n - 1);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let (xa, xb) = (clamp(x0, self.width), clamp(x0 + 1.0, self.width));
        let (ya, yb) = (clamp(y0, self.height), clamp(y0 + 1.0, self.height));
        let lerp = |a: [f32; 3], b: [f32; 3], t: f32| [0, 1, 2].map(|c| a[c] + t * (b[c] - a[c]));
        let top = lerp(self.texel(xa, ya), self.texel(xb, ya), fx);
        let bottom = lerp(self.texel(xa, yb), self.texel(xb, yb), fx);
        lerp(top, bottom, fy).map(|c| c.clamp(0.0, 1.0))
    }
}

/// A mesh with texture coordinates per triangle corner and a texture per triangle.
#[derive(Clone, Debug)]
pub struct TexturedMesh {
    pub mesh: TriangleMesh,
    pub uvs: Vec<[f64; 2]>,
    /// Per triangle of `mesh`: its corners' indices into `uvs`.
    pub uv_triangles: Vec<Option<[u32; 3]>>,
    /// Per triangle of `mesh`: an index into `textures`.
    pub triangle_texture: Vec<Option<u32>>,
    pub textures: Vec<Texture>,
}

/// One material of an `.mtl` file: its diffuse map, with the `-o` / `-s` offset and scale of
/// its texture coordinates.
struct Material {
    name: String,
    map_kd: Option<(PathBuf, UvTransform)>,
}

/// uv ↦ uv · scale + offset (`map_Kd -s`, `-o`).
#[derive(Clone, Copy, Debug, PartialEq)]
struct UvTransform {
    offset: [f64; 2],
    scale: [f64; 2],
}

impl TexturedMesh {
    /// A mesh without texture.
    pub fn untextured(mesh: TriangleMesh) -> TexturedMesh {
        let n = mesh.triangles.len();
        TexturedMesh {
            mesh,
            uvs: Vec::new(),
            uv_triangles: vec![None; n],
            triangle_texture: vec![None; n],
            textures: Vec::new(),
        }
    }

    /// Reads a scan: `.ply` as a plain mesh (its vertex colours, if any), `.obj` with its texture
    /// coordinates and the `map_Kd` images its materials name. Triangles are kept as the file has
    /// them, degenerate ones included (a lookup never hits them). An `.mtl` or image that cannot
    /// be read is an error naming that file; an OBJ without `mtllib` has no texture.
    pub fn read(path: &Path) -> Result<TexturedMesh> {
        let is_obj = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("obj"));
        if !is_obj {
            let mut mesh = TriangleMesh::parse_file(path)?;
            mesh.validate_structure()
                .map_err(|e| Error::file(path, e))?;
            mesh.drop_degenerate();
            return Ok(TexturedMesh::untextured(mesh));
        }
        let bytes = std::fs::read(path).map_err(|e| Error::file(path, e))?;
        if bytes.is_empty() {
            return Err(Error::file(path, "empty file"));
        }
        let (mesh, tex) = super::obj::parse_textured(&bytes)
            .map_err(|e| Error::file(path, super::one_line(&e)))?;
        mesh.validate_structure()
            .map_err(|e| Error::file(path, e))?;
        let dir = path.parent().unwrap_or(Path::new(""));
        let mut materials: Vec<Material> = Vec::new();
        for lib in &tex.mtllibs {
            for file in library_files(dir, lib) {
                materials.extend(read_mtl(&file)?);
            }
        }
        // Textures by path, each read once however many materials share it.
        let mut textures: Vec<Texture> = Vec::new();
        let mut by_material: Vec<Option<(u32, UvTransform)>> = Vec::new();
        for m in &materials {
            by_material.push(match &m.map_kd {
                None => None,
                Some((p, xf)) => {
                    let k = match textures.iter().position(|t| t.path == *p) {
                        Some(k) => k,
                        None => {
                            textures.push(Texture::read(p)?);
                            textures.len() - 1
                        }
                    };
                    Some((k as u32, *xf))
                }
            });
        }
        let find = |name: &str| materials.iter().rposition(|m| m.name == name);
        // Faces before any `usemtl` take the only textured material when there is exactly one:
        // single-texture scanners' files often never say `usemtl`.
        let only = {
            let textured: Vec<usize> = (0..materials.len())
                .filter(|&k| by_material[k].is_some())
                .collect();
            (textured.len() == 1).then(|| textured[0])
        };
        let per_name: Vec<Option<usize>> = tex.materials.iter().map(|n| find(n)).collect();
        let mut uvs = tex.uvs;
        // Each material's -o / -s applies to its own faces' coordinates: triangles of different
        // materials sharing a `vt` get their own copy of it.
        let mut moved: std::collections::HashMap<(u32, usize), u32> = Default::default();
        let mut uv_triangles = tex.uv_triangles;
        let mut triangle_texture = vec![None; mesh.triangles.len()];
        for t in 0..mesh.triangles.len() {
            let mat = match tex.triangle_material[t] {
                Some(k) => per_name[k as usize],
                None => only,
            };
            let Some((tx, xf)) = mat.and_then(|k| by_material[k]) else {
                continue;
            };
            let Some(corners) = uv_triangles[t].as_mut() else {
                continue;
            };
            triangle_texture[t] = Some(tx);
            let (o, s) = (xf.offset, xf.scale);
            if o != [0.0; 2] || s != [1.0; 2] {
                let m = mat.unwrap_or(0);
                for c in corners.iter_mut() {
                    *c = *moved.entry((*c, m)).or_insert_with(|| {
                        let uv = uvs[*c as usize];
                        uvs.push([uv[0] * s[0] + o[0], uv[1] * s[1] + o[1]]);
                        (uvs.len() - 1) as u32
                    });
                }
            }
        }
        Ok(TexturedMesh {
            mesh,
            uvs,
            uv_triangles,
            triangle_texture,
            textures,
        })
    }

    /// Some triangle has texture coordinates and a texture.
    pub fn has_texture(&self) -> bool {
        self.triangle_texture.iter().any(Option::is_some)
    }

    /// The texture's colour at barycentric weights `bary` of `triangle`, or None where that
    /// triangle has no texture.
    pub fn texture_color(&self, triangle: u32, bary: [f64; 3]) -> Option<[f32; 3]> {
        let t = triangle as usize;
        let tex = &self.textures[self.triangle_texture[t]? as usize];
        let corners = self.uv_triangles[t]?;
        let mut uv = [0.0; 2];
        for (c, w) in corners.iter().zip(bary) {
            let q = self.uvs[*c as usize];
            uv[0] += w * q[0];
            uv[1] += w * q[1];
        }
        // Coordinates scaled past f64's range by a material's -s have no texel.
        uv.iter().all(|c| c.is_finite()).then(|| tex.sample(uv))
    }

    /// The vertex colours' barycentric interpolation (RGB), or None without vertex colours.
    pub fn vertex_color(&self, triangle: u32, bary: [f64; 3]) -> Option<[f32; 3]> {
        let colors = self.mesh.colors.as_ref()?;
        let tri = self.mesh.triangles[triangle as usize];
        let mut c = [0.0f32; 3];
        for (v, w) in tri.iter().zip(bary) {
            let k = colors[*v as usize];
            for a in 0..3 {
                c[a] += w as f32 * k[a];
            }
        }
        Some(c.map(|x| x.clamp(0.0, 1.0)))
    }
}

/// The `.mtl` files of one `mtllib` line: the whole argument when it names a file (a name with
/// spaces), else each word, as the format has it.
fn library_files(dir: &Path, lib: &str) -> Vec<PathBuf> {
    let whole = beside(dir, lib);
    if whole.is_file() || !lib.contains(char::is_whitespace) {
        return vec![whole];
    }
    lib.split_whitespace().map(|w| beside(dir, w)).collect()
}

/// `name` relative to `dir` (an absolute name as is), without `./` steps, so that messages name
/// the file as a user would; Windows separators as `/`.
fn beside(dir: &Path, name: &str) -> PathBuf {
    let name = name.replace('\\', "/");
    dir.join(
        Path::new(&name)
            .components()
            .filter(|c| *c != std::path::Component::CurDir)
            .collect::<PathBuf>(),
    )
}

fn read_mtl(path: &Path) -> Result<Vec<Material>> {
    let bytes = std::fs::read(path).map_err(|e| {
        Error::file(
            path,
            Error::new(
                ErrorKind::Io,
                format!("cannot read the material library: {e}"),
            ),
        )
    })?;
    let text = String::from_utf8_lossy(&bytes);
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut out: Vec<Material> = Vec::new();
    for (line_no, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        let at = |what: String| {
            Error::file(
                path,
                super::one_line(&format!("line {}: {what}", line_no + 1)),
            )
        };
        let (key, rest) = line
            .split_once(char::is_whitespace)
            .map_or((line, ""), |(k, r)| (k, r.trim()));
        match key {
            "newmtl" => out.push(Material {
                name: rest.to_string(),
                map_kd: None,
            }),
            k if k.eq_ignore_ascii_case("map_Kd") => {
                let Some(m) = out.last_mut() else {
                    return Err(at("map_Kd before any newmtl".into()));
                };
                let (file, offset, scale) = map_options(rest).map_err(at)?;
                m.map_kd = Some((beside(dir, &file), UvTransform { offset, scale }));
            }
            _ => {}
        }
    }
    Ok(out)
}

/// A `map_Kd` statement's file name and its texture-coordinate offset and scale; the other
/// options (blending, bump multipliers, channels) do not change a diffuse colour lookup.
fn map_options(rest: &str) -> std::result::Result<(String, [f64; 2], [f64; 2]), String> {
    let words: Vec<&str> = rest.split_whitespace().collect();
    let (mut o, mut s) = ([0.0; 2], [1.0; 2]);
    let mut i = 0;
    let number = |w: &str| w.parse::<f64>().ok().filter(|x| x.is_finite());
    while i < words.len() && words[i].starts_with('-') {
        let opt = words[i];
        i += 1;
        match opt {
            "-o" | "-s" | "-t" => {
                let mut vals = Vec::new();
                while vals.len() < 3 && i < words.len() && number(words[i]).is_some() {
                    vals.extend(number(words[i]));
                    i += 1;
                }
                if vals.is_empty() {
                    return Err(format!("map_Kd option {opt} needs numbers"));
                }
                let target = match opt {
                    "-o" => &mut o,
                    "-s" => &mut s,
                    _ => continue,
                };
                target[0] = vals[0];
                if let Some(&v) = vals.get(1) {
                    target[1] = v;
                }
            }
            "-mm" => i += 2,
            _ => i += 1,
        }
    }
    if i >= words.len() {
        return Err("map_Kd names no file".into());
    }
    Ok((words[i..].join(" "), o, s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_lookup_flips_v_and_hits_texel_centres() {
        // 2 × 2: top row red, green; bottom row blue, white.
        let rgb = vec![255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255];
        let t = Texture::from_rgb8(Path::new("t.png"), 2, 2, rgb).unwrap();
        assert_eq!(t.sample([0.25, 0.75]), [1.0, 0.0, 0.0]);
        assert_eq!(t.sample([0.75, 0.75]), [0.0, 1.0, 0.0]);
        assert_eq!(t.sample([0.25, 0.25]), [0.0, 0.0, 1.0]);
        // The edges clamp; u = 1 is the right edge, 1.25 repeats to 0.25.
        assert_eq!(t.sample([1.0, 1.0]), [0.0, 1.0, 0.0]);
        assert_eq!(t.sample([1.25, -0.75]), [0.0, 0.0, 1.0]);
        let mid = t.sample([0.5, 0.5]);
        for (m, e) in mid.iter().zip([0.5, 0.5, 0.5]) {
            assert!((m - e).abs() < 1e-6, "{mid:?}");
        }
    }

    #[test]
    fn ear_clipped_polygons_keep_their_texture_corners() {
        // A concave L whose fan folds outside it, so ear clipping moves its triangles; each vt
        // is its vertex's (x, y) / 10, listed in another order than the vertices.
        let l = [[10, 0], [10, 5], [5, 5], [5, 10], [0, 10], [0, 0]];
        let mut obj = String::new();
        for [x, y] in l {
            obj += &format!("v {x} {y} 0\n");
        }
        for [x, y] in l.iter().rev() {
            obj += &format!("vt {} {}\n", *x as f64 / 10.0, *y as f64 / 10.0);
        }
        obj += "f 1/6 2/5 3/4 4/3 5/2 6/1\nf 1/6 6/1 2/5\nf 1 2 3\n";
        let (mesh, tex) = super::super::obj::parse_textured(obj.as_bytes()).unwrap();
        assert_eq!(mesh.triangles.len(), 6);
        assert_eq!(tex.uv_triangles.len(), 6);
        for (t, uv) in mesh.triangles.iter().zip(&tex.uv_triangles[..5]) {
            let uv = uv.unwrap();
            for (v, c) in t.iter().zip(uv) {
                let p = mesh.positions[*v as usize];
                assert_eq!(
                    tex.uvs[c as usize],
                    [p[0] / 10.0, p[1] / 10.0],
                    "{t:?} {uv:?}"
                );
            }
        }
        assert_eq!(tex.uv_triangles[5], None);
        let bad = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n";
        assert!(super::super::obj::parse_textured(bad.as_bytes()).is_err());
        // Without texture coordinates asked for, the same faces read as before.
        assert_eq!(
            super::super::obj::parse(bad.as_bytes())
                .unwrap()
                .triangles
                .len(),
            1
        );
    }

    #[test]
    fn map_kd_options_and_names_with_spaces() {
        assert_eq!(
            map_options("-s 2 3 1 -blendu on my tex.png").unwrap(),
            ("my tex.png".into(), [0.0, 0.0], [2.0, 3.0])
        );
        assert!(map_options("-o 1").is_err());
    }
}
