//! The writer: statismo 0.9, type for type as Basel's files (see the module comment in `mod.rs`).

use super::h5_string::{escape, write_string, write_string_attribute};
use super::layout::{normalize_group, transpose_into};
use super::{check, InFile, StatismoModel};
use crate::error::{Error, Result};
use hdf5::{Extents, Group};
use std::path::{Path, PathBuf};

/// Writes `m` as a statismo 0.9 file at `path`, replacing any file there only once the new
/// one is complete (it is written beside it, then renamed).
pub fn write(path: &Path, m: &StatismoModel) -> Result<()> {
    check(m).map_err(|p| Error::file(path, p))?;
    crate::output::write_atomic(path, |tmp| {
        let file = create_file(tmp)
            .map_err(|_| Error::file(path, format!("cannot create {}", tmp.display())))?;
        let written = write_model(&file, "", m);
        let closed = file
            .close()
            .map_err(|e| format!("cannot finish writing: {e}"));
        written.and(closed).map_err(|p| Error::file(path, p))
    })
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

const REPRESENTER_ATTRIBUTES: [(&str, &str); 4] = [
    ("datasetType", "POLYGON_MESH"),
    ("name", "itkStandardMeshRepresenter"),
    ("version/majorVersion", "0"),
    ("version/minorVersion", "9"),
];

fn write_model(file: &hdf5::File, group: &str, m: &StatismoModel) -> InFile<()> {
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
        // A name is a string too; escaped, it still cannot hold '/' or be "." (see check()).
        let key = escape(key);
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

fn open_or_create_groups(file: &hdf5::File, prefix: &str) -> InFile<Group> {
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

fn new_group(parent: &Group, full: &str) -> InFile<Group> {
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
) -> InFile<()> {
    let name = full.rsplit('/').next().unwrap_or(full);
    parent
        .new_dataset::<T>()
        .shape(shape)
        .create(name)
        .and_then(|ds| ds.write_raw(data))
        .map_err(|e| format!("{full}: {e}"))
}
