//! A minimal FlatBuffers reader: tables with their vtables, vectors of scalars and of tables,
//! strings and scalars, read straight from a byte slice. Every offset is checked against the
//! buffer (and every field against its table), so a truncated or corrupt file gives an
//! [`FbError`] naming what was wrong, never a panic or an out-of-bounds read.
//!
//! The layout (flatbuffers.dev, "internals"): a buffer starts with a `u32` offset to its root
//! table. A table starts with an `i32` that, subtracted from the table's position, gives its
//! vtable: `u16` vtable size in bytes, `u16` size of the table's inline data, then one `u16`
//! per field, that field's offset from the table start (0 = absent, read the default). An
//! offset field (table, vector, string) holds a `u32` relative to its own position; a vector
//! is a `u32` length followed by its elements, a vector of tables holds such offsets, and a
//! string is a byte vector (followed by a 0 the reader does not need). All little-endian.

use std::fmt;
use std::marker::PhantomData;

/// What was wrong with a buffer, in words (the caller adds the file name).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FbError(pub String);

impl fmt::Display for FbError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

pub type FbResult<T> = std::result::Result<T, FbError>;

fn fail<T>(m: impl Into<String>) -> FbResult<T> {
    Err(FbError(m.into()))
}

/// `len` bytes at `pos`, or an error when they run past the end.
pub fn bytes_at(buf: &[u8], pos: usize, len: usize) -> FbResult<&[u8]> {
    match pos.checked_add(len) {
        Some(end) if end <= buf.len() => Ok(&buf[pos..end]),
        _ => fail(format!(
            "truncated: {len} bytes at offset {pos} run past the end ({} bytes)",
            buf.len()
        )),
    }
}

/// A little-endian scalar as FlatBuffers stores it.
pub trait Scalar: Copy {
    const SIZE: usize;
    /// From exactly `SIZE` bytes.
    fn from_le(b: &[u8]) -> Self;
}

macro_rules! scalar {
    ($($t:ty),*) => {$(
        impl Scalar for $t {
            const SIZE: usize = std::mem::size_of::<$t>();
            fn from_le(b: &[u8]) -> Self {
                let mut a = [0u8; std::mem::size_of::<$t>()];
                a.copy_from_slice(b);
                <$t>::from_le_bytes(a)
            }
        }
    )*};
}
scalar!(u8, i8, u16, i16, u32, i32, u64, i64, f32, f64);

impl Scalar for bool {
    const SIZE: usize = 1;
    fn from_le(b: &[u8]) -> Self {
        b[0] != 0
    }
}

/// The scalar at `pos`.
pub fn scalar_at<T: Scalar>(buf: &[u8], pos: usize) -> FbResult<T> {
    bytes_at(buf, pos, T::SIZE).map(T::from_le)
}

/// The position a `u32` offset stored at `pos` points to.
fn follow(buf: &[u8], pos: usize) -> FbResult<usize> {
    let off = scalar_at::<u32>(buf, pos)? as usize;
    match pos.checked_add(off) {
        Some(t) if t < buf.len() => Ok(t),
        _ => fail(format!(
            "offset {off} at {pos} points past the end ({} bytes)",
            buf.len()
        )),
    }
}

/// One table: its position, its vtable and the size of its inline data, all checked.
#[derive(Clone, Copy, Debug)]
pub struct Table<'a> {
    buf: &'a [u8],
    pos: usize,
    vtable: usize,
    vtable_len: usize,
    inline_len: usize,
}

impl<'a> Table<'a> {
    /// The root table of a buffer.
    pub fn root(buf: &'a [u8]) -> FbResult<Table<'a>> {
        if buf.len() < 8 {
            return fail(format!(
                "truncated: {} bytes, too short for a FlatBuffer",
                buf.len()
            ));
        }
        let pos = follow(buf, 0)?;
        Table::at(buf, pos)
    }

    /// The table that starts at `pos`.
    pub fn at(buf: &'a [u8], pos: usize) -> FbResult<Table<'a>> {
        let soff = scalar_at::<i32>(buf, pos)? as i64;
        let vtable = pos as i64 - soff;
        if vtable < 0 || vtable as u64 > buf.len() as u64 {
            return fail(format!(
                "table at {pos}: vtable offset {soff} points outside the buffer"
            ));
        }
        let vtable = vtable as usize;
        let vtable_len = scalar_at::<u16>(buf, vtable)? as usize;
        let inline_len = scalar_at::<u16>(buf, vtable + 2)? as usize;
        if vtable_len < 4 || !vtable_len.is_multiple_of(2) {
            return fail(format!("table at {pos}: bad vtable size {vtable_len}"));
        }
        bytes_at(buf, vtable, vtable_len)
            .map_err(|e| FbError(format!("table at {pos}: vtable {}", e.0)))?;
        if inline_len < 4 {
            return fail(format!("table at {pos}: bad inline size {inline_len}"));
        }
        bytes_at(buf, pos, inline_len).map_err(|e| FbError(format!("table at {pos}: {}", e.0)))?;
        Ok(Table {
            buf,
            pos,
            vtable,
            vtable_len,
            inline_len,
        })
    }

    /// Where field `id` lives (absolute), with `size` bytes inside the table; `None` if absent.
    fn field(&self, id: usize, size: usize) -> FbResult<Option<usize>> {
        let slot = 4 + 2 * id;
        if slot + 2 > self.vtable_len {
            return Ok(None);
        }
        let off = scalar_at::<u16>(self.buf, self.vtable + slot)? as usize;
        if off == 0 {
            return Ok(None);
        }
        if off < 4 || off + size > self.inline_len {
            return fail(format!(
                "table at {}: field {id} at {off} lies outside the table's {} bytes",
                self.pos, self.inline_len
            ));
        }
        Ok(Some(self.pos + off))
    }

    /// Whether field `id` is present.
    pub fn has(&self, id: usize) -> FbResult<bool> {
        Ok(self.field(id, 1)?.is_some())
    }

    /// A scalar field, or `default` when absent.
    pub fn scalar<T: Scalar>(&self, id: usize, default: T) -> FbResult<T> {
        match self.field(id, T::SIZE)? {
            Some(p) => scalar_at(self.buf, p),
            None => Ok(default),
        }
    }

    /// The position an offset field points to.
    fn target(&self, id: usize) -> FbResult<Option<usize>> {
        match self.field(id, 4)? {
            Some(p) => follow(self.buf, p).map(Some),
            None => Ok(None),
        }
    }

    /// A sub-table field.
    pub fn table(&self, id: usize) -> FbResult<Option<Table<'a>>> {
        match self.target(id)? {
            Some(t) => Table::at(self.buf, t).map(Some),
            None => Ok(None),
        }
    }

    /// (start of the elements, length) of a vector field whose elements take `size` bytes.
    fn vector_at(&self, id: usize, size: usize) -> FbResult<Option<(usize, usize)>> {
        let Some(t) = self.target(id)? else {
            return Ok(None);
        };
        let len = scalar_at::<u32>(self.buf, t)? as usize;
        let start = t + 4;
        let bytes = len
            .checked_mul(size)
            .ok_or_else(|| FbError(format!("vector at {t}: length {len} overflows")))?;
        bytes_at(self.buf, start, bytes)
            .map_err(|e| FbError(format!("vector at {t} of {len} elements: {}", e.0)))?;
        Ok(Some((start, len)))
    }

    /// A vector of scalars.
    pub fn vector<T: Scalar>(&self, id: usize) -> FbResult<Option<Vector<'a, T>>> {
        Ok(self.vector_at(id, T::SIZE)?.map(|(start, len)| Vector {
            bytes: &self.buf[start..start + len * T::SIZE],
            _t: PhantomData,
        }))
    }

    /// A vector of scalars copied out, empty when absent.
    pub fn vec_or_empty<T: Scalar>(&self, id: usize) -> FbResult<Vec<T>> {
        Ok(self
            .vector::<T>(id)?
            .map(|v| v.to_vec())
            .unwrap_or_default())
    }

    /// A `[ubyte]` field as a slice of the buffer.
    pub fn bytes(&self, id: usize) -> FbResult<Option<&'a [u8]>> {
        Ok(self.vector::<u8>(id)?.map(|v| v.bytes))
    }

    /// A string field, which must end in its 0 byte as FlatBuffers writes it (invalid UTF-8 is
    /// replaced: a name is for reading only).
    pub fn string(&self, id: usize) -> FbResult<Option<String>> {
        let Some((start, len)) = self.vector_at(id, 1)? else {
            return Ok(None);
        };
        if scalar_at::<u8>(self.buf, start + len)? != 0 {
            return fail(format!("string at {} lacks its terminating 0", start - 4));
        }
        let b = &self.buf[start..start + len];
        Ok(Some(String::from_utf8_lossy(b).into_owned()))
    }

    /// A vector of tables.
    pub fn tables(&self, id: usize) -> FbResult<Option<Tables<'a>>> {
        Ok(self.vector_at(id, 4)?.map(|(start, len)| Tables {
            buf: self.buf,
            start,
            len,
        }))
    }
}

/// A vector of scalars inside a buffer.
#[derive(Clone, Copy, Debug)]
pub struct Vector<'a, T> {
    bytes: &'a [u8],
    _t: PhantomData<T>,
}

impl<T: Scalar> Vector<'_, T> {
    pub fn len(&self) -> usize {
        self.bytes.len() / T::SIZE
    }
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }
    pub fn get(&self, i: usize) -> Option<T> {
        (i < self.len()).then(|| T::from_le(&self.bytes[i * T::SIZE..(i + 1) * T::SIZE]))
    }
    pub fn to_vec(&self) -> Vec<T> {
        self.bytes.chunks_exact(T::SIZE).map(T::from_le).collect()
    }
}

/// A vector of tables inside a buffer; each element is checked when it is read.
#[derive(Clone, Copy, Debug)]
pub struct Tables<'a> {
    buf: &'a [u8],
    start: usize,
    len: usize,
}

impl<'a> Tables<'a> {
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn get(&self, i: usize) -> FbResult<Table<'a>> {
        if i >= self.len {
            return fail(format!("index {i} past a vector of {} tables", self.len));
        }
        let p = self.start + 4 * i;
        Table::at(self.buf, follow(self.buf, p)?)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A tiny FlatBuffers builder for tests: writes forwards (offsets point to later bytes,
    /// which FlatBuffers allows), tables with their vtable in front of them.
    #[derive(Default)]
    pub(crate) struct Builder {
        pub buf: Vec<u8>,
    }

    /// A field of a table under construction.
    pub(crate) enum Field {
        Absent,
        U8(u8),
        I32(i32),
        U32(u32),
        F32(f32),
        /// An offset, patched later with [`Builder::patch`].
        Offset,
    }

    impl Builder {
        pub fn align(&mut self, a: usize) {
            while !self.buf.len().is_multiple_of(a) {
                self.buf.push(0);
            }
        }
        /// Reserve the root offset; patch it with `set_root`.
        pub fn start(ident: &[u8; 4]) -> Builder {
            let mut b = Builder::default();
            b.buf.extend_from_slice(&[0, 0, 0, 0]);
            b.buf.extend_from_slice(ident);
            b
        }
        pub fn set_root(&mut self, table: usize) {
            self.buf[0..4].copy_from_slice(&(table as u32).to_le_bytes());
        }
        /// Writes a table; returns (table position, positions of its offset fields in order).
        pub fn table(&mut self, fields: &[Field]) -> (usize, Vec<usize>) {
            self.align(4);
            let n = fields.len();
            // inline layout: soffset (4) then each present field in a 4-byte slot
            let vt_len = 4 + 2 * n;
            let vt_pos = self.buf.len();
            let mut offs = Vec::new();
            let mut inline = 4usize;
            for f in fields {
                if matches!(f, Field::Absent) {
                    offs.push(0u16);
                } else {
                    offs.push(inline as u16);
                    inline += 4;
                }
            }
            self.buf.extend_from_slice(&(vt_len as u16).to_le_bytes());
            self.buf.extend_from_slice(&(inline as u16).to_le_bytes());
            for o in &offs {
                self.buf.extend_from_slice(&o.to_le_bytes());
            }
            self.align(4);
            let t = self.buf.len();
            self.buf
                .extend_from_slice(&((t - vt_pos) as i32).to_le_bytes());
            let mut patches = Vec::new();
            for f in fields {
                let p = self.buf.len();
                match f {
                    Field::Absent => continue,
                    Field::U8(v) => self.buf.extend_from_slice(&[*v, 0, 0, 0]),
                    Field::I32(v) => self.buf.extend_from_slice(&v.to_le_bytes()),
                    Field::U32(v) => self.buf.extend_from_slice(&v.to_le_bytes()),
                    Field::F32(v) => self.buf.extend_from_slice(&v.to_le_bytes()),
                    Field::Offset => {
                        self.buf.extend_from_slice(&[0; 4]);
                        patches.push(p);
                    }
                }
            }
            (t, patches)
        }
        /// Points the offset slot at `slot` to absolute position `to`.
        pub fn patch(&mut self, slot: usize, to: usize) {
            let rel = (to - slot) as u32;
            self.buf[slot..slot + 4].copy_from_slice(&rel.to_le_bytes());
        }
        /// A vector of scalars given as little-endian element bytes; returns its position.
        pub fn vector(&mut self, len: usize, elems: &[u8]) -> usize {
            self.align(4);
            let p = self.buf.len();
            self.buf.extend_from_slice(&(len as u32).to_le_bytes());
            self.buf.extend_from_slice(elems);
            p
        }
        pub fn i32s(&mut self, v: &[i32]) -> usize {
            let b: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
            self.vector(v.len(), &b)
        }
        pub fn string(&mut self, s: &str) -> usize {
            let mut b = s.as_bytes().to_vec();
            b.push(0);
            self.vector(s.len(), &b)
        }
        /// A vector of table offsets, to be patched: returns (position, element slots).
        pub fn offsets(&mut self, n: usize) -> (usize, Vec<usize>) {
            let p = self.vector(n, &vec![0; 4 * n]);
            (p, (0..n).map(|i| p + 4 + 4 * i).collect())
        }
    }

    /// root { 0: u32 = 7, 1: absent, 2: string "hi", 3: [i32] = [1,-2,3], 4: [table {0: f32}] }
    fn sample() -> Vec<u8> {
        let mut b = Builder::start(b"TEST");
        let (root, slots) = b.table(&[
            Field::U32(7),
            Field::Absent,
            Field::Offset,
            Field::Offset,
            Field::Offset,
        ]);
        b.set_root(root);
        let s = b.string("hi");
        b.patch(slots[0], s);
        let v = b.i32s(&[1, -2, 3]);
        b.patch(slots[1], v);
        let (tv, elems) = b.offsets(2);
        b.patch(slots[2], tv);
        for (i, e) in elems.iter().enumerate() {
            let (t, _) = b.table(&[Field::F32(0.5 + i as f32)]);
            b.patch(*e, t);
        }
        b.buf
    }

    #[test]
    fn reads_a_hand_built_buffer() {
        let buf = sample();
        let root = Table::root(&buf).unwrap();
        assert_eq!(root.scalar::<u32>(0, 0).unwrap(), 7);
        assert_eq!(root.scalar::<u32>(1, 42).unwrap(), 42, "absent → default");
        assert!(!root.has(1).unwrap());
        assert_eq!(
            root.scalar::<i32>(9, -1).unwrap(),
            -1,
            "past the vtable → default"
        );
        assert_eq!(root.string(2).unwrap().as_deref(), Some("hi"));
        assert_eq!(root.vec_or_empty::<i32>(3).unwrap(), vec![1, -2, 3]);
        let v = root.vector::<i32>(3).unwrap().unwrap();
        assert_eq!((v.len(), v.get(1), v.get(3)), (3, Some(-2), None));
        let ts = root.tables(4).unwrap().unwrap();
        assert_eq!(ts.len(), 2);
        assert_eq!(ts.get(1).unwrap().scalar::<f32>(0, 0.0).unwrap(), 1.5);
        assert!(ts.get(2).is_err());
        assert!(root.tables(1).unwrap().is_none());
    }

    #[test]
    fn every_truncation_is_an_error_or_a_short_read_never_a_panic() {
        let buf = sample();
        for n in 0..buf.len() {
            let cut = &buf[..n];
            // Walk everything; any step may fail, none may panic.
            let _ = (|| -> FbResult<()> {
                let root = Table::root(cut)?;
                root.scalar::<u32>(0, 0)?;
                root.string(2)?;
                root.vec_or_empty::<i32>(3)?;
                if let Some(ts) = root.tables(4)? {
                    for i in 0..ts.len() {
                        ts.get(i)?.scalar::<f32>(0, 0.0)?;
                    }
                }
                Ok(())
            })();
        }
        assert!(Table::root(&buf[..5]).is_err());
    }

    #[test]
    fn corrupt_offsets_are_errors() {
        let mut buf = sample();
        // Root offset past the end.
        buf[0..4].copy_from_slice(&10_000u32.to_le_bytes());
        assert!(Table::root(&buf).is_err());
        let mut buf = sample();
        let root_pos = u32::from_le_bytes(buf[0..4].try_into().unwrap()) as usize;
        // A vtable offset that points before the buffer.
        buf[root_pos..root_pos + 4].copy_from_slice(&(i32::MAX).to_le_bytes());
        assert!(Table::root(&buf).is_err());
        // A vector that claims 2^31 elements.
        let buf = sample();
        let root = Table::root(&buf).unwrap();
        let vpos = root.target(3).unwrap().unwrap();
        let mut bad = buf.clone();
        bad[vpos..vpos + 4].copy_from_slice(&0x8000_0000u32.to_le_bytes());
        assert!(Table::root(&bad).unwrap().vector::<i32>(3).is_err());
    }

    #[test]
    fn random_bytes_never_panic() {
        // A small xorshift so the test needs no seedable RNG crate features.
        let mut s = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let base = sample();
        for round in 0..2000 {
            let mut buf = if round % 2 == 0 {
                base.clone()
            } else {
                (0..(next() % 200) as usize).map(|_| next() as u8).collect()
            };
            if !buf.is_empty() {
                for _ in 0..(next() % 8) {
                    let i = (next() as usize) % buf.len();
                    buf[i] = next() as u8;
                }
            }
            let _ = (|| -> FbResult<()> {
                let root = Table::root(&buf)?;
                for id in 0..6 {
                    let _ = root.scalar::<u32>(id, 0);
                    let _ = root.string(id);
                    let _ = root.vec_or_empty::<i32>(id);
                    if let Ok(Some(ts)) = root.tables(id) {
                        for i in 0..ts.len().min(4) {
                            let _ = ts.get(i).and_then(|t| t.scalar::<f32>(0, 0.0));
                        }
                    }
                }
                Ok(())
            })();
        }
    }
}
