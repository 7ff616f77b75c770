//! Where a model's arrays sit in the file, as the reader and the writer both need it: HDF5 paths
//! under the model's group, and statismo's row-major (3N, r) basis against our column-major one.

/// "", "/" → ""; "shape", "/shape/" → "/shape": the prefix of every HDF5 path in messages.
pub(super) fn normalize_group(group: &str) -> String {
    group
        .split('/')
        .filter(|c| !c.is_empty())
        .fold(String::new(), |acc, c| acc + "/" + c)
}

/// `dst[c * dst_stride + r] = src[r * cols + c]` for a `rows × cols` row-major `src`, in tiles
/// so both sides stay in cache.
pub(super) fn transpose_into(
    src: &[f32],
    rows: usize,
    cols: usize,
    dst: &mut [f32],
    dst_stride: usize,
) {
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
