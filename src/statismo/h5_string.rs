//! statismo's strings, the one place below hdf5-metno: it makes fixed-length strings
//! null-*padded* and cannot be asked for the null-*terminated* ones statismo writes (C `H5T_C_S1`
//! with a size), so a few HDF5 C calls, declared in `mod raw` because hdf5-metno does not
//! re-export hdf5-sys, build that type and move the string bytes with it. Attribute names
//! containing '/' (`version/majorVersion`) need nothing special: attribute names are not paths
//! to HDF5, and hdf5-metno hands them to `H5Acreate2`/`H5Aopen` unchanged.

use super::Problem;
use hdf5::plist::CharEncoding;
use hdf5::{Container, Datatype, Group};

pub(super) fn write_string(parent: &Group, full: &str, value: &str) -> Problem<()> {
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

pub(super) fn write_string_attribute(parent: &Group, name: &str, value: &str) -> Problem<()> {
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

/// The first of the `count` fixed-length strings in `c` (a dataset, or an attribute if
/// `is_attr`), up to its first NUL, whatever its padding.
pub(super) fn read_fixed(
    c: &Container,
    is_attr: bool,
    count: usize,
    full: &str,
) -> Problem<String> {
    let dtype = c.dtype().map_err(|e| format!("{full}: {e}"))?;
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
