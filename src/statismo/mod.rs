//! statismo's HDF5 model files, the format scalismo writes and the Basel Face Models ship in.
//!
//! The layout is `shared/reference/statismo-layout.md`, read off a file written by Basel's
//! tools; the writer reproduces it type for type, because scalismo's reader looks datasets and
//! attributes up by exact name and type. The reader is more forgiving: float64 and integer
//! datasets are converted, a missing `/modelinfo` is empty provenance, a missing `/version` means
//! 0.9, and format 0.8 files (basis stored as U·√λ) are rescaled to an orthonormal basis, as
//! scalismo does.
//!
//! Strings are the one place below hdf5-metno: it makes fixed-length strings null-*padded* and
//! cannot be asked for the null-*terminated* ones statismo writes (C `H5T_C_S1` with a size), so
//! a few HDF5 C calls, declared in `mod raw` because hdf5-metno does not re-export hdf5-sys, build
//! that type and move the string bytes with it. Attribute names containing '/'
//! (`version/majorVersion`) need nothing special: attribute names are not paths to HDF5, and
//! hdf5-metno hands them to `H5Acreate2`/`H5Aopen` unchanged.

use crate::error::{Error, Result};
use hdf5::plist::CharEncoding;
use hdf5::types::{FloatSize, IntSize, TypeDescriptor, VarLenAscii, VarLenUnicode};
use hdf5::{Container, Dataset, Datatype, Extents, Group, Hyperslab, LocationType, SliceOrIndex};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What went wrong, before `Error::file` puts the file's name in front.
type Problem<T> = std::result::Result<T, String>;

/// A linear Gaussian model on a triangle mesh in statismo's layout:
/// x = mean + basis · diag(sqrt(variance)) · α, plus isotropic noise.
#[derive(Clone, Debug, PartialEq)]
pub struct StatismoModel {
    /// 3N, interleaved x0 y0 z0 x1 …; positions, not displacements from `points`.
    pub mean: Vec<f32>,
    /// 3N × r, column-major (column i is `basis[i*3N..(i+1)*3N]`), orthonormal columns.
    pub basis: Vec<f32>,
    /// r, the number of basis columns.
    pub rank: usize,
    /// r eigenvalues, decreasing, in the square of the mean's unit.
    pub variance: Vec<f32>,
    pub noise_variance: f32,
    /// N reference vertices (statismo's "representer").
    pub points: Vec<[f32; 3]>,
    /// M triangles indexing `points`.
    pub cells: Vec<[u32; 3]>,
    /// Free-form provenance written under /modelinfo (build time, builder name, and a parameters
    /// string e.g. the kernel config TOML).
    pub info: ModelInfo,
}

/// Provenance. `parameters` become one string dataset each under
/// `modelinfo/modelBuilder-0/parameters`, named by key; HDF5 lists a group's members by name,
/// so they read back sorted by key.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ModelInfo {
    pub build_time: String,
    pub builder_name: String,
    pub parameters: Vec<(String, String)>,
}

impl StatismoModel {
    pub fn num_points(&self) -> usize {
        self.points.len()
    }

    /// Basis column `i` (length 3N).
    pub fn basis_column(&self, i: usize) -> &[f32] {
        let len = 3 * self.points.len();
        &self.basis[i * len..(i + 1) * len]
    }
}

/// Writes `m` as a statismo 0.9 file at `path`, replacing any file there only once the new
/// one is complete (it is written beside it, then renamed).
pub fn write(path: &Path, m: &StatismoModel) -> Result<()> {
    check(m).map_err(|p| Error::file(path, p))?;
    let name = path
        .file_name()
        .ok_or_else(|| Error::file(path, "not a file name"))?;
    let partial = path.with_file_name(format!(".{}.partial", name.to_string_lossy()));
    let file = create_file(&partial)
        .map_err(|_| Error::file(path, format!("cannot create {}", partial.display())))?;
    let written = write_model(&file, "", m);
    let closed = file
        .close()
        .map_err(|e| format!("cannot finish writing: {e}"));
    let renamed =
        || std::fs::rename(&partial, path).map_err(|e| format!("cannot rename the new file: {e}"));
    if let Err(problem) = written.and(closed).and_then(|()| renamed()) {
        let _ = std::fs::remove_file(&partial);
        return Err(Error::file(path, problem));
    }
    Ok(())
}

/// Reads the statismo model at the root of the file at `path`.
pub fn read(path: &Path) -> Result<StatismoModel> {
    let file = open_file(path)?;
    read_from_group(&file, "", path)
}

/// Writes `m` under `group` ("" or "/" = the root; "shape" = /shape, as BFM-2017 lays out
/// /shape, /color and /expression), creating the group if needed. `/version` goes to the file's
/// root, where statismo and scalismo read it whatever the model's group, unless the file has
/// one already. Open `file` with [`create_file`].
pub fn write_in_group(file: &hdf5::File, group: &str, m: &StatismoModel) -> Result<()> {
    let path = PathBuf::from(file.filename());
    check(m).map_err(|p| Error::file(&path, p))?;
    write_model(file, group, m).map_err(|p| Error::file(&path, p))
}

/// Reads the model under `group` ("" = the root). `/version` is looked up in the group first,
/// then at the root. Errors name `path_for_errors` and the HDF5 path of the problem.
pub fn read_from_group(
    file: &hdf5::File,
    group: &str,
    path_for_errors: &Path,
) -> Result<StatismoModel> {
    read_model(file, group)
        .map(|(m, _)| m)
        .map_err(|p| Error::file(path_for_errors, p))
}

/// Opens an HDF5 file for reading, with the checks and messages `read` uses, for readers of
/// several models in one file (BFM-2017). HDF5's file locking is off, see [`create_file`].
pub fn open_file(path: &Path) -> Result<hdf5::File> {
    let meta =
        std::fs::metadata(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
    if meta.is_dir() {
        return Err(Error::file(path, "is a directory, not an HDF5 file"));
    }
    if meta.len() == 0 {
        return Err(Error::file(path, "empty file, not an HDF5 file"));
    }
    hdf5::File::with_options()
        .with_fapl(|p| p.file_locking(false))
        .open(path)
        .map_err(|e| Error::file(path, format!("not a readable HDF5 file ({e})")))
}

/// Creates (truncates) an HDF5 file for [`write_in_group`]. HDF5 1.10 `flock`s open files
/// without close-on-exec, so a process that any thread starts while a file is open keeps the
/// lock for its whole life and later opens of that file fail ("unable to lock file"); model
/// files are written once and then only read, so they go without.
pub fn create_file(path: &Path) -> Result<hdf5::File> {
    hdf5::File::with_options()
        .with_fapl(|p| p.file_locking(false))
        .create(path)
        .map_err(|e| Error::file(path, format!("cannot create an HDF5 file: {e}")))
}

/// Human-readable summary for `facemorph info`: every group, dataset (shape, type) and
/// attribute, then for each model found (at the root, or in top-level groups such as /shape):
/// N, M, rank, variances and provenance.
pub fn describe(path: &Path) -> Result<String> {
    let file = open_file(path)?;
    let fail = |p: String| Error::file(path, p);
    let mut out = String::new();
    let _ = writeln!(out, "{}", path.display());
    let root = file.group("/").map_err(|e| fail(format!("/: {e}")))?;
    walk(&root, "", &mut out).map_err(fail)?;

    let mut models = Vec::new();
    if is_model_group(&root) {
        models.push(String::new());
    } else {
        for name in root.member_names().map_err(|e| fail(format!("/: {e}")))? {
            if let Ok(g) = root.group(&name) {
                if is_model_group(&g) {
                    models.push(name);
                }
            }
        }
    }
    if models.is_empty() {
        return Err(fail(
            "no statismo model here (no group holding model/ and representer/)".into(),
        ));
    }
    for group in models {
        let (m, (major, minor)) = read_model(&file, &group).map_err(fail)?;
        summarize(&mut out, &format!("/{group}"), &m, major, minor);
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Writing

const REPRESENTER_ATTRIBUTES: [(&str, &str); 4] = [
    ("datasetType", "POLYGON_MESH"),
    ("name", "itkStandardMeshRepresenter"),
    ("version/majorVersion", "0"),
    ("version/minorVersion", "9"),
];

/// Everything the reader would refuse, refused before a byte is written.
fn check(m: &StatismoModel) -> Problem<()> {
    let n = m.points.len();
    if n == 0 {
        return Err("model has no points".into());
    }
    if n > i32::MAX as usize {
        return Err(format!(
            "{n} points do not fit statismo's int32 cell indices"
        ));
    }
    let len = 3 * n;
    if m.mean.len() != len {
        return Err(format!(
            "mean has {} values, expected 3N = {len}",
            m.mean.len()
        ));
    }
    if Some(m.basis.len()) != len.checked_mul(m.rank) {
        return Err(format!(
            "basis has {} values, expected 3N × rank = {len} × {}",
            m.basis.len(),
            m.rank
        ));
    }
    if m.variance.len() != m.rank {
        return Err(format!(
            "{} variances for rank {}",
            m.variance.len(),
            m.rank
        ));
    }
    finite("mean", &m.mean)?;
    finite("basis", &m.basis)?;
    finite("variance", &m.variance)?;
    finite("points", m.points.as_flattened())?;
    if let Some(i) = m.variance.iter().position(|&v| v < 0.0) {
        return Err(format!("variance {i} is negative ({})", m.variance[i]));
    }
    if !(m.noise_variance.is_finite() && m.noise_variance >= 0.0) {
        return Err(format!(
            "noise variance {} is not a finite non-negative number",
            m.noise_variance
        ));
    }
    if let Some(t) = m
        .cells
        .iter()
        .position(|c| c.iter().any(|&v| v as usize >= n))
    {
        return Err(format!(
            "triangle {t} {:?} indexes past the {n} points",
            m.cells[t]
        ));
    }
    let mut keys: Vec<&str> = Vec::new();
    for (key, value) in &m.info.parameters {
        if key.is_empty() || key == "." || key.contains('/') {
            return Err(format!(
                "parameter name {key:?} cannot name an HDF5 dataset (empty, '.' or has '/')"
            ));
        }
        if keys.contains(&key.as_str()) {
            return Err(format!("parameter {key:?} appears twice"));
        }
        keys.push(key);
        no_nul(key, value)?;
    }
    no_nul("build time", &m.info.build_time)?;
    no_nul("builder name", &m.info.builder_name)
}

fn finite(what: &str, values: &[f32]) -> Problem<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(format!("{what}: value {i} is {}", values[i])),
        None => Ok(()),
    }
}

// A null-terminated string ends at its first NUL, so one inside would be cut off on reading.
fn no_nul(what: &str, s: &str) -> Problem<()> {
    if s.contains('\0') {
        return Err(format!("{what} contains a NUL character"));
    }
    Ok(())
}

fn write_model(file: &hdf5::File, group: &str, m: &StatismoModel) -> Problem<()> {
    let prefix = normalize_group(group);
    let base = open_or_create_groups(file, &prefix)?;
    let n = m.points.len();
    let (len, r) = (3 * n, m.rank);
    let at = |name: &str| format!("{prefix}/{name}");

    let model = new_group(&base, &at("model"))?;
    write_numbers(&model, &at("model/mean"), len, &m.mean)?;
    {
        // One transposed copy: HDF5 stores the basis row-major (3N, r), we hold it column-major,
        // and hdf5-metno writes hyperslabs only from ndarray views, which we do not depend on.
        let mut rows = vec![0f32; m.basis.len()];
        transpose_into(&m.basis, r, len, &mut rows, r);
        write_numbers(&model, &at("model/pcaBasis"), (len, r), &rows)?;
    }
    write_numbers(&model, &at("model/pcaVariance"), r, &m.variance)?;
    write_numbers(&model, &at("model/noiseVariance"), 1, &[m.noise_variance])?;

    let representer = new_group(&base, &at("representer"))?;
    for (name, value) in REPRESENTER_ATTRIBUTES {
        write_string_attribute(&representer, name, value)
            .map_err(|e| format!("{}: attribute {name}: {e}", at("representer")))?;
    }
    let mut coords = vec![0f32; len];
    for (i, p) in m.points.iter().enumerate() {
        for k in 0..3 {
            coords[k * n + i] = p[k];
        }
    }
    write_numbers(&representer, &at("representer/points"), (3, n), &coords)?;
    let tris = m.cells.len();
    let mut cells = vec![0i32; 3 * tris];
    for (t, c) in m.cells.iter().enumerate() {
        for k in 0..3 {
            // check() bounded every index by N ≤ i32::MAX.
            cells[k * tris + t] = c[k] as i32;
        }
    }
    write_numbers(&representer, &at("representer/cells"), (3, tris), &cells)?;

    let info = new_group(&base, &at("modelinfo"))?;
    write_string(&info, &at("modelinfo/build-time"), &m.info.build_time)?;
    let builder = new_group(&info, &at("modelinfo/modelBuilder-0"))?;
    write_string(
        &builder,
        &at("modelinfo/modelBuilder-0/buildTime"),
        &m.info.build_time,
    )?;
    write_string(
        &builder,
        &at("modelinfo/modelBuilder-0/builderName"),
        &m.info.builder_name,
    )?;
    let parameters = new_group(&builder, &at("modelinfo/modelBuilder-0/parameters"))?;
    for (key, value) in &m.info.parameters {
        write_string(
            &parameters,
            &at(&format!("modelinfo/modelBuilder-0/parameters/{key}")),
            value,
        )?;
    }
    new_group(&builder, &at("modelinfo/modelBuilder-0/dataInfo"))?;

    if !file.link_exists("version") {
        let version = file
            .create_group("version")
            .map_err(|e| format!("/version: {e}"))?;
        for (name, value) in [("majorVersion", 0i32), ("minorVersion", 9)] {
            let full = format!("/version/{name}");
            version
                .new_dataset::<i32>()
                .shape(())
                .create(name)
                .and_then(|ds| ds.write_scalar(&value))
                .map_err(|e| format!("{full}: {e}"))?;
        }
    }
    Ok(())
}

/// "", "/" → ""; "shape", "/shape/" → "/shape": the prefix of every HDF5 path in messages.
fn normalize_group(group: &str) -> String {
    group
        .split('/')
        .filter(|c| !c.is_empty())
        .fold(String::new(), |acc, c| acc + "/" + c)
}

fn open_or_create_groups(file: &hdf5::File, prefix: &str) -> Problem<Group> {
    let mut g = file.group("/").map_err(|e| format!("/: {e}"))?;
    let mut here = String::new();
    for name in prefix.split('/').filter(|c| !c.is_empty()) {
        here = format!("{here}/{name}");
        g = if g.link_exists(name) {
            g.group(name)
        } else {
            g.create_group(name)
        }
        .map_err(|e| format!("{here}: {e}"))?;
    }
    Ok(g)
}

fn new_group(parent: &Group, full: &str) -> Problem<Group> {
    let name = full.rsplit('/').next().unwrap_or(full);
    parent
        .create_group(name)
        .map_err(|e| format!("{full}: {e}"))
}

fn write_numbers<T: hdf5::H5Type>(
    parent: &Group,
    full: &str,
    shape: impl Into<Extents>,
    data: &[T],
) -> Problem<()> {
    let name = full.rsplit('/').next().unwrap_or(full);
    parent
        .new_dataset::<T>()
        .shape(shape)
        .create(name)
        .and_then(|ds| ds.write_raw(data))
        .map_err(|e| format!("{full}: {e}"))
}

fn write_string(parent: &Group, full: &str, value: &str) -> Problem<()> {
    let name = full.rsplit('/').next().unwrap_or(full);
    let (dtype, bytes) = string_type(value).map_err(|e| format!("{full}: {e}"))?;
    let ds = parent
        .new_dataset_builder()
        .empty_as(&dtype)
        .shape(1)
        .create(name)
        .map_err(|e| format!("{full}: {e}"))?;
    let status = hdf5::sync::sync(|| unsafe {
        raw::H5Dwrite(
            ds.id(),
            dtype.id(),
            raw::H5S_ALL,
            raw::H5S_ALL,
            raw::H5P_DEFAULT,
            bytes.as_ptr().cast(),
        )
    });
    if status < 0 {
        return Err(format!("{full}: writing the string failed"));
    }
    Ok(())
}

fn write_string_attribute(parent: &Group, name: &str, value: &str) -> Problem<()> {
    let (dtype, bytes) = string_type(value)?;
    // ASCII names keep the version-1 attribute message that pre-1.8 readers expect.
    let attr = parent
        .new_attr_builder()
        .empty_as(&dtype)
        .shape(1)
        .char_encoding(CharEncoding::Ascii)
        .create(name)
        .map_err(|e| e.to_string())?;
    let status =
        hdf5::sync::sync(|| unsafe { raw::H5Awrite(attr.id(), dtype.id(), bytes.as_ptr().cast()) });
    if status < 0 {
        return Err("writing the string failed".into());
    }
    Ok(())
}

/// statismo's string type for `value` (fixed length = bytes + 1, null-terminated; ASCII, or
/// UTF-8 when the text needs it) and the bytes to write with it.
fn string_type(value: &str) -> Problem<(Datatype, Vec<u8>)> {
    let mut bytes = value.as_bytes().to_vec();
    bytes.push(0);
    let utf8 = !value.is_ascii();
    let dtype = hdf5::sync::sync(|| unsafe {
        let id = raw::H5Tcopy(*hdf5::globals::H5T_C_S1);
        if id < 0 {
            return Err("cannot copy H5T_C_S1".to_string());
        }
        // Owned from here on, so it is closed on every path.
        let dtype = hdf5::from_id::<Datatype>(id).map_err(|e| e.to_string())?;
        if raw::H5Tset_size(id, bytes.len()) < 0
            || (utf8 && raw::H5Tset_cset(id, raw::H5T_CSET_UTF8) < 0)
        {
            return Err("cannot size the string type".to_string());
        }
        Ok(dtype)
    })?;
    Ok((dtype, bytes))
}

/// `dst[c * dst_stride + r] = src[r * cols + c]` for a `rows × cols` row-major `src`, in tiles
/// so both sides stay in cache.
fn transpose_into(src: &[f32], rows: usize, cols: usize, dst: &mut [f32], dst_stride: usize) {
    const TILE: usize = 32;
    for r0 in (0..rows).step_by(TILE) {
        for c0 in (0..cols).step_by(TILE) {
            for r in r0..(r0 + TILE).min(rows) {
                let row = &src[r * cols..(r + 1) * cols];
                for c in c0..(c0 + TILE).min(cols) {
                    dst[c * dst_stride + r] = row[c];
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Reading

fn is_model_group(g: &Group) -> bool {
    g.link_exists("model") && g.link_exists("representer")
}

/// The model under `group` and the statismo version it was read as.
fn read_model(file: &hdf5::File, group: &str) -> Problem<(StatismoModel, (i64, i64))> {
    let prefix = normalize_group(group);
    let at = |name: &str| format!("{prefix}/{name}");
    let here = if prefix.is_empty() { "/" } else { &prefix };
    let base = file
        .group(here)
        .map_err(|_| format!("{here}: no such group"))?;
    let model = sub_group(&base, &at("model"))?;
    let representer = sub_group(&base, &at("representer"))?;

    // Shapes first, so a malformed file fails before anything large is read.
    let points_ds = dataset(&representer, &at("representer/points"))?;
    let n = match points_ds.shape()[..] {
        [3, n] if n > 0 => n,
        ref s => {
            return Err(format!(
                "{}: shape {}, expected (3, N) with N > 0",
                at("representer/points"),
                shape_text(s)
            ))
        }
    };
    let len = n
        .checked_mul(3)
        .ok_or_else(|| format!("{}: {n} points overflow", at("representer/points")))?;
    let cells_ds = dataset(&representer, &at("representer/cells"))?;
    let tris = match cells_ds.shape()[..] {
        [3, m] => m,
        ref s => {
            return Err(format!(
                "{}: shape {}, expected (3, M)",
                at("representer/cells"),
                shape_text(s)
            ))
        }
    };
    let mean_ds = dataset(&model, &at("model/mean"))?;
    expect_vector(&mean_ds, &at("model/mean"), len, "3N")?;
    let variance_ds = dataset(&model, &at("model/pcaVariance"))?;
    let rank = vector_len(&variance_ds).ok_or_else(|| {
        format!(
            "{}: shape {}, expected (r,)",
            at("model/pcaVariance"),
            shape_text(&variance_ds.shape())
        )
    })?;
    let basis_ds = dataset(&model, &at("model/pcaBasis"))?;
    match basis_ds.shape()[..] {
        [rows, cols] if rows == len && cols == rank => {}
        [rows, cols] if rows == len => {
            return Err(format!(
                "{}: {cols} columns but pcaVariance has {rank} values",
                at("model/pcaBasis")
            ))
        }
        ref s => {
            return Err(format!(
                "{}: shape {}, expected (3N, r) = ({len}, {rank})",
                at("model/pcaBasis"),
                shape_text(s)
            ))
        }
    }
    let noise_ds = dataset(&model, &at("model/noiseVariance"))?;
    expect_vector(&noise_ds, &at("model/noiseVariance"), 1, "1")?;
    let (major, minor) = read_version(file, &base, &prefix)?;
    if !matches!((major, minor), (0, 8) | (0, 9) | (1, _)) {
        return Err(format!("unsupported statismo version {major}.{minor}"));
    }

    let coords = read_floats(&points_ds, &at("representer/points"))?;
    let points = (0..n)
        .map(|i| [coords[i], coords[n + i], coords[2 * n + i]])
        .collect();
    let indices = read_ints(&cells_ds, &at("representer/cells"))?;
    let mut cells = Vec::with_capacity(tris);
    for t in 0..tris {
        let c = [indices[t], indices[tris + t], indices[2 * tris + t]];
        if c.iter().any(|&v| v < 0 || v >= n as i64) {
            return Err(format!(
                "{}: triangle {t} {c:?} indexes outside the {n} points",
                at("representer/cells")
            ));
        }
        cells.push(c.map(|v| v as u32));
    }
    let mean = read_floats(&mean_ds, &at("model/mean"))?;
    let variance = read_floats(&variance_ds, &at("model/pcaVariance"))?;
    if let Some(i) = variance.iter().position(|&v| v < 0.0) {
        return Err(format!(
            "{}: variance {i} is negative ({})",
            at("model/pcaVariance"),
            variance[i]
        ));
    }
    let noise_variance = read_floats(&noise_ds, &at("model/noiseVariance"))?[0];
    if noise_variance < 0.0 {
        return Err(format!(
            "{}: negative ({noise_variance})",
            at("model/noiseVariance")
        ));
    }
    let mut basis = read_basis(&basis_ds, &at("model/pcaBasis"), len, rank)?;
    if (major, minor) == (0, 8) {
        // Format 0.8 stored U·√λ; recover U, with scalismo's cut-off for null components.
        for (column, &v) in basis.chunks_exact_mut(len).zip(&variance) {
            let s = (v as f64).sqrt();
            let inv = if s > 1e-8 { (1.0 / s) as f32 } else { 0.0 };
            column.iter_mut().for_each(|x| *x *= inv);
        }
    }
    let info = read_info(&base, &prefix)?;
    Ok((
        StatismoModel {
            mean,
            basis,
            rank,
            variance,
            noise_variance,
            points,
            cells,
            info,
        },
        (major, minor),
    ))
}

fn sub_group(parent: &Group, full: &str) -> Problem<Group> {
    let name = full.rsplit('/').next().unwrap_or(full);
    if !parent.link_exists(name) {
        return Err(format!("{full}: missing"));
    }
    parent
        .group(name)
        .map_err(|_| format!("{full}: not a group"))
}

fn dataset(parent: &Group, full: &str) -> Problem<Dataset> {
    let name = full.rsplit('/').next().unwrap_or(full);
    if !parent.link_exists(name) {
        return Err(format!("{full}: missing"));
    }
    parent
        .dataset(name)
        .map_err(|_| format!("{full}: not a dataset"))
}

/// The length of a dataset that is a vector: scalar, (n,), or any shape with at most one
/// dimension other than 1, as other writers produce (n, 1).
fn vector_len(ds: &Dataset) -> Option<usize> {
    let shape = ds.shape();
    if shape.iter().filter(|&&d| d != 1).count() > 1 {
        return None;
    }
    shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d))
}

fn expect_vector(ds: &Dataset, full: &str, len: usize, what: &str) -> Problem<()> {
    match vector_len(ds) {
        Some(l) if l == len => Ok(()),
        _ => Err(format!(
            "{full}: shape {}, expected ({what},) = ({len},)",
            shape_text(&ds.shape())
        )),
    }
}

fn descriptor(c: &Container, full: &str) -> Problem<TypeDescriptor> {
    c.dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(|e| format!("{full}: unreadable type ({e})"))
}

/// How many values `c` holds, refusing what no intact file could hold before anything is
/// allocated for it: a corrupt header can claim any shape, and hdf5-metno's own element count
/// overflows on some. Data stored as is must fit in the file; `packed` data (chunked datasets,
/// which may be compressed) is allowed 1000 times the file's size.
fn claimed_len(c: &Container, full: &str, packed: bool) -> Problem<usize> {
    let shape = c.shape();
    let too_big = || {
        format!(
            "{full}: shape {} is more data than the file holds (corrupt header?)",
            shape_text(&shape)
        )
    };
    let n = shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(too_big)?;
    let value_bytes = c.dtype().map_err(|e| format!("{full}: {e}"))?.size();
    let file_bytes = c.file().map_err(|e| format!("{full}: {e}"))?.size();
    let limit = file_bytes as u128 * if packed { 1000 } else { 1 };
    if n as u128 * value_bytes as u128 > limit {
        return Err(too_big());
    }
    Ok(n)
}

/// A zeroed buffer for the values of `ds`.
fn buffer<T: Clone + Default>(ds: &Dataset, full: &str) -> Problem<Vec<T>> {
    Ok(vec![T::default(); claimed_len(ds, full, ds.is_chunked())?])
}

/// Float32 as stored (bitwise); float64 and integers converted. Every value must be finite.
fn read_floats(ds: &Dataset, full: &str) -> Problem<Vec<f32>> {
    let values = match descriptor(ds, full)? {
        TypeDescriptor::Float(FloatSize::U4) => {
            let mut v = buffer::<f32>(ds, full)?;
            ds.read_into_raw(&mut v)
                .map_err(|e| format!("{full}: {e}"))?;
            v
        }
        TypeDescriptor::Float(_) | TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => {
            let mut wide = buffer::<f64>(ds, full)?;
            ds.read_into_raw(&mut wide)
                .map_err(|e| format!("{full}: {e}"))?;
            wide.into_iter().map(|x| x as f32).collect()
        }
        other => {
            return Err(format!(
                "{full}: expected numbers, found {}",
                type_name(&other)
            ))
        }
    };
    finite(full, &values)?;
    Ok(values)
}

fn read_ints(ds: &Dataset, full: &str) -> Problem<Vec<i64>> {
    match descriptor(ds, full)? {
        TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => {
            let mut v = buffer::<i64>(ds, full)?;
            ds.read_into_raw(&mut v)
                .map_err(|e| format!("{full}: {e}"))?;
            Ok(v)
        }
        other => Err(format!(
            "{full}: expected integers, found {}",
            type_name(&other)
        )),
    }
}

/// The (3N, r) row-major basis as column-major, read in blocks of rows so that no second full
/// copy is ever held.
fn read_basis(ds: &Dataset, full: &str, len: usize, rank: usize) -> Problem<Vec<f32>> {
    // The shape was checked to be (len, rank).
    let mut basis = buffer::<f32>(ds, full)?;
    if basis.is_empty() {
        return Ok(basis);
    }
    let wide = match descriptor(ds, full)? {
        TypeDescriptor::Float(FloatSize::U4) => false,
        TypeDescriptor::Float(_) | TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => true,
        other => {
            return Err(format!(
                "{full}: expected numbers, found {}",
                type_name(&other)
            ))
        }
    };
    let block = ((1usize << 22) / rank).max(1);
    let mut row0 = 0;
    while row0 < len {
        let row1 = (row0 + block).min(len);
        let rows_sel =
            Hyperslab::from(vec![SliceOrIndex::from(row0..row1), SliceOrIndex::from(..)]);
        let rows: Vec<f32> = if wide {
            let a = ds
                .read_slice_2d::<f64, _>(rows_sel)
                .map_err(|e| format!("{full}: {e}"))?;
            a.iter().map(|&x| x as f32).collect()
        } else {
            let a = ds
                .read_slice_2d::<f32, _>(rows_sel)
                .map_err(|e| format!("{full}: {e}"))?;
            a.iter().copied().collect()
        };
        if let Some(k) = rows.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "{full}: value at row {}, column {} is {}",
                row0 + k / rank,
                k % rank,
                rows[k]
            ));
        }
        transpose_into(&rows, row1 - row0, rank, &mut basis[row0..], len);
        row0 = row1;
    }
    Ok(basis)
}

fn read_version(file: &hdf5::File, base: &Group, prefix: &str) -> Problem<(i64, i64)> {
    let (group, at) = if base.link_exists("version") {
        (base.group("version"), format!("{prefix}/version"))
    } else if file.link_exists("version") {
        (file.group("version"), "/version".to_string())
    } else {
        return Ok((0, 9));
    };
    let group = group.map_err(|_| format!("{at}: not a group"))?;
    let read = |name: &str| -> Problem<i64> {
        let full = format!("{at}/{name}");
        let ds = dataset(&group, &full)?;
        expect_vector(&ds, &full, 1, "1")?;
        Ok(read_ints(&ds, &full)?[0])
    };
    Ok((read("majorVersion")?, read("minorVersion")?))
}

fn read_info(base: &Group, prefix: &str) -> Problem<ModelInfo> {
    let mut info = ModelInfo::default();
    if !base.link_exists("modelinfo") {
        return Ok(info);
    }
    let at = format!("{prefix}/modelinfo");
    let modelinfo = sub_group(base, &at)?;
    let text = |g: &Group, full: &str| -> Problem<Option<String>> {
        let name = full.rsplit('/').next().unwrap_or(full);
        if !g.link_exists(name) {
            return Ok(None);
        }
        let ds = dataset(g, full)?;
        read_string(&ds, false, full).map(Some)
    };
    let build_time = text(&modelinfo, &format!("{at}/build-time"))?;
    let builder_at = format!("{at}/modelBuilder-0");
    if modelinfo.link_exists("modelBuilder-0") {
        let builder = sub_group(&modelinfo, &builder_at)?;
        info.build_time = text(&builder, &format!("{builder_at}/buildTime"))?.unwrap_or_default();
        info.builder_name =
            text(&builder, &format!("{builder_at}/builderName"))?.unwrap_or_default();
        if builder.link_exists("parameters") {
            let params_at = format!("{builder_at}/parameters");
            let params = sub_group(&builder, &params_at)?;
            let names = params
                .member_names()
                .map_err(|e| format!("{params_at}: {e}"))?;
            for name in names {
                if matches!(params.loc_type_by_name(&name), Ok(LocationType::Dataset)) {
                    let value = text(&params, &format!("{params_at}/{name}"))?.unwrap_or_default();
                    info.parameters.push((name, value));
                }
            }
        }
    }
    if let Some(t) = build_time {
        info.build_time = t;
    }
    Ok(info)
}

/// The first element of a string dataset or attribute, fixed or variable length; numbers are
/// formatted, since other tools store numeric parameters as numbers.
fn read_string(c: &Container, is_attr: bool, full: &str) -> Problem<String> {
    // Strings are small: the generous limit spares asking a dataset for its layout.
    let count = claimed_len(c, full, true)?;
    if count == 0 {
        return Err(format!("{full}: empty"));
    }
    let fail = |e: hdf5::Error| format!("{full}: {e}");
    match descriptor(c, full)? {
        TypeDescriptor::FixedAscii(_) | TypeDescriptor::FixedUnicode(_) => {
            let dtype = c.dtype().map_err(fail)?;
            let size = dtype.size();
            let mut bytes = vec![0u8; size * count];
            // Read with the file's own type: no conversion, any length.
            let status = hdf5::sync::sync(|| unsafe {
                let buf = bytes.as_mut_ptr().cast();
                if is_attr {
                    raw::H5Aread(c.id(), dtype.id(), buf)
                } else {
                    raw::H5Dread(
                        c.id(),
                        dtype.id(),
                        raw::H5S_ALL,
                        raw::H5S_ALL,
                        raw::H5P_DEFAULT,
                        buf,
                    )
                }
            });
            if status < 0 {
                return Err(format!("{full}: reading the string failed"));
            }
            let first = &bytes[..size];
            let end = first.iter().position(|&b| b == 0).unwrap_or(size);
            Ok(String::from_utf8_lossy(&first[..end]).into_owned())
        }
        TypeDescriptor::VarLenAscii => Ok(c.read_raw::<VarLenAscii>().map_err(fail)?[0]
            .as_str()
            .to_owned()),
        TypeDescriptor::VarLenUnicode => Ok(c.read_raw::<VarLenUnicode>().map_err(fail)?[0]
            .as_str()
            .to_owned()),
        TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => {
            Ok(c.read_raw::<i64>().map_err(fail)?[0].to_string())
        }
        TypeDescriptor::Float(_) => Ok(c.read_raw::<f64>().map_err(fail)?[0].to_string()),
        other => Err(format!(
            "{full}: expected a string, found {}",
            type_name(&other)
        )),
    }
}

// ---------------------------------------------------------------------------------------------
// Describing

fn type_name(t: &TypeDescriptor) -> String {
    let bits = |s: &IntSize| *s as usize * 8;
    match t {
        TypeDescriptor::Float(FloatSize::U4) => "float32".into(),
        TypeDescriptor::Float(FloatSize::U8) => "float64".into(),
        TypeDescriptor::Integer(s) => format!("int{}", bits(s)),
        TypeDescriptor::Unsigned(s) => format!("uint{}", bits(s)),
        TypeDescriptor::FixedAscii(n) => format!("ascii string[{n}]"),
        TypeDescriptor::FixedUnicode(n) => format!("utf-8 string[{n}]"),
        TypeDescriptor::VarLenAscii => "variable-length ascii string".into(),
        TypeDescriptor::VarLenUnicode => "variable-length utf-8 string".into(),
        other => format!("{other:?}"),
    }
}

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [] => "()".into(),
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A string's value shortened to one line for the listing.
fn preview(s: &str) -> String {
    let line = s.lines().next().unwrap_or("");
    let mut p: String = line.chars().take(60).collect();
    if p.len() < s.len() {
        p.push('…');
    }
    format!("{p:?}")
}

fn walk(g: &Group, prefix: &str, out: &mut String) -> Problem<()> {
    let here = if prefix.is_empty() { "/" } else { prefix };
    list_attributes(g, here, out);
    let names = g.member_names().map_err(|e| format!("{here}: {e}"))?;
    for name in names {
        let full = format!("{prefix}/{name}");
        match g.loc_type_by_name(&name) {
            Ok(LocationType::Group) => {
                let _ = writeln!(out, "  {full}/");
                let sub = g.group(&name).map_err(|e| format!("{full}: {e}"))?;
                walk(&sub, &full, out)?;
            }
            Ok(LocationType::Dataset) => {
                let ds = g.dataset(&name).map_err(|e| format!("{full}: {e}"))?;
                let _ = write!(out, "  {full}  {}", shape_text(&ds.shape()));
                let t = descriptor(&ds, &full)?;
                let _ = write!(out, "  {}", type_name(&t));
                // Text and tiny numeric datasets (versions, noise variance) show their values.
                if is_text(&t) || claimed_len(&ds, &full, true).is_ok_and(|n| n <= 4) {
                    let values = if is_text(&t) {
                        read_string(&ds, false, &full).map(|s| preview(&s))
                    } else {
                        numbers_text(&ds, &t)
                    };
                    if let Ok(v) = values {
                        let _ = write!(out, "  {v}");
                    }
                }
                out.push('\n');
                list_attributes(&ds, &full, out);
            }
            _ => {
                let _ = writeln!(out, "  {full}  (not a group or dataset)");
            }
        }
    }
    Ok(())
}

fn numbers_text(ds: &Dataset, t: &TypeDescriptor) -> Problem<String> {
    let values: Vec<String> = match t {
        TypeDescriptor::Integer(_) | TypeDescriptor::Unsigned(_) => ds
            .read_raw::<i64>()
            .map_err(|e| e.to_string())?
            .iter()
            .map(i64::to_string)
            .collect(),
        TypeDescriptor::Float(_) => ds
            .read_raw::<f64>()
            .map_err(|e| e.to_string())?
            .iter()
            .map(f64::to_string)
            .collect(),
        _ => return Err("not numbers".into()),
    };
    Ok(values.join(" "))
}

fn is_text(t: &TypeDescriptor) -> bool {
    matches!(
        t,
        TypeDescriptor::FixedAscii(_)
            | TypeDescriptor::FixedUnicode(_)
            | TypeDescriptor::VarLenAscii
            | TypeDescriptor::VarLenUnicode
    )
}

fn list_attributes(loc: &hdf5::Location, full: &str, out: &mut String) {
    for name in loc.attr_names().unwrap_or_default() {
        let _ = write!(out, "  {full} @{name}");
        if let Ok(attr) = loc.attr(&name) {
            let _ = write!(out, "  {}", shape_text(&attr.shape()));
            if let Ok(t) = descriptor(&attr, full) {
                let _ = write!(out, "  {}", type_name(&t));
                if let Ok(s) = read_string(&attr, true, full) {
                    let _ = write!(out, "  {}", preview(&s));
                }
            }
        }
        out.push('\n');
    }
}

fn summarize(out: &mut String, group: &str, m: &StatismoModel, major: i64, minor: i64) {
    let total: f64 = m.variance.iter().map(|&v| v as f64).sum();
    let _ = writeln!(out, "\nmodel at {group} (statismo {major}.{minor})");
    let _ = writeln!(
        out,
        "  N = {} points, M = {} triangles, rank r = {}",
        m.points.len(),
        m.cells.len(),
        m.rank
    );
    let _ = write!(out, "  total variance {total:.6e}");
    if let (Some(&first), true) = (m.variance.first(), total > 0.0) {
        let _ = write!(
            out,
            " (first component {:.1}%)",
            100.0 * first as f64 / total
        );
    }
    let _ = writeln!(out, ", noise variance {:e}", m.noise_variance);
    if !m.variance.is_empty() {
        let shown: Vec<String> = m
            .variance
            .iter()
            .take(5)
            .map(|v| format!("{v:.4e}"))
            .collect();
        let more = if m.rank > 5 {
            format!(" … {:.4e}", m.variance[m.rank - 1])
        } else {
            String::new()
        };
        let _ = writeln!(out, "  variances {}{more}", shown.join(" "));
    }
    let _ = writeln!(out, "  build time: {}", m.info.build_time);
    let _ = writeln!(out, "  builder: {}", m.info.builder_name);
    for (key, value) in &m.info.parameters {
        let mut lines = value.lines();
        let _ = writeln!(out, "  parameter {key} = {}", lines.next().unwrap_or(""));
        for line in lines {
            let _ = writeln!(out, "      {line}");
        }
    }
}

/// The HDF5 C calls behind the strings (see the module comment). Signatures as in HDF5 1.10+
/// (`hid_t` is int64, `herr_t` int, enums int); the library itself is the one hdf5-metno-sys
/// links. Call only under `hdf5::sync::sync`, which holds hdf5-metno's lock and has silenced
/// HDF5's error printing.
mod raw {
    use std::os::raw::{c_int, c_void};

    pub type Hid = i64;
    pub const H5S_ALL: Hid = 0;
    pub const H5P_DEFAULT: Hid = 0;
    pub const H5T_CSET_UTF8: c_int = 1;

    extern "C" {
        pub fn H5Tcopy(type_id: Hid) -> Hid;
        pub fn H5Tset_size(type_id: Hid, size: usize) -> c_int;
        pub fn H5Tset_cset(type_id: Hid, cset: c_int) -> c_int;
        pub fn H5Dwrite(
            dset: Hid,
            mem_type: Hid,
            mem_space: Hid,
            file_space: Hid,
            xfer: Hid,
            buf: *const c_void,
        ) -> c_int;
        pub fn H5Dread(
            dset: Hid,
            mem_type: Hid,
            mem_space: Hid,
            file_space: Hid,
            xfer: Hid,
            buf: *mut c_void,
        ) -> c_int;
        pub fn H5Awrite(attr: Hid, mem_type: Hid, buf: *const c_void) -> c_int;
        pub fn H5Aread(attr: Hid, mem_type: Hid, buf: *mut c_void) -> c_int;
    }
}
