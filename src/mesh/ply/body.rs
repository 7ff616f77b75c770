//! Decoding PLY bodies value by value: binary (either byte order) and ascii.

use super::header::{Element, Kind, Scalar};

/// A body decoder: binary or ascii values, one at a time.
pub(super) trait Body {
    fn scalar(&mut self, t: Scalar) -> Result<f64, String>;
    fn skip(&mut self, n: u64, t: Scalar) -> Result<(), String> {
        for _ in 0..n {
            self.scalar(t)?;
        }
        Ok(())
    }
    /// Fails where `count` instances of `el` cannot fit in what is left of the file.
    fn check_room(&self, el: &Element) -> Result<(), String>;
    /// Fails on data after the last element.
    fn finish(&mut self) -> Result<(), String>;
    /// How many instances of `el` could possibly follow: a safe capacity to reserve.
    fn max_instances(&self, el: &Element) -> usize;
}

pub(super) struct Binary<'a> {
    pub(super) data: &'a [u8],
    pub(super) pos: usize,
    pub(super) big_endian: bool,
}

impl Binary<'_> {
    fn min_size(el: &Element) -> usize {
        el.props
            .iter()
            .map(|p| match p.kind {
                Kind::Scalar(t) => t.size(),
                Kind::List { count, .. } => count.size(),
            })
            .sum()
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let bytes = self
            .data
            .get(self.pos..self.pos + N)
            .ok_or("the file is truncated (it ends before the header's counts are met)")?;
        self.pos += N;
        let mut a: [u8; N] = bytes.try_into().expect("slice of length N");
        if self.big_endian {
            a.reverse();
        }
        Ok(a)
    }
}

impl Body for Binary<'_> {
    fn scalar(&mut self, t: Scalar) -> Result<f64, String> {
        // Bytes are put in little-endian order by `take`.
        Ok(match t {
            Scalar::I8 => i8::from_le_bytes(self.take()?) as f64,
            Scalar::U8 => u8::from_le_bytes(self.take()?) as f64,
            Scalar::I16 => i16::from_le_bytes(self.take()?) as f64,
            Scalar::U16 => u16::from_le_bytes(self.take()?) as f64,
            Scalar::I32 => i32::from_le_bytes(self.take()?) as f64,
            Scalar::U32 => u32::from_le_bytes(self.take()?) as f64,
            Scalar::F32 => f32::from_le_bytes(self.take()?) as f64,
            Scalar::F64 => f64::from_le_bytes(self.take()?),
        })
    }

    fn skip(&mut self, n: u64, t: Scalar) -> Result<(), String> {
        let left = (self.data.len() - self.pos) as u64;
        let need = n.saturating_mul(t.size() as u64);
        if need > left {
            return Err("the file is truncated (a list runs past the end of the file)".into());
        }
        self.pos += need as usize;
        Ok(())
    }

    fn check_room(&self, el: &Element) -> Result<(), String> {
        let left = (self.data.len() - self.pos) as u64;
        let need = el.count.saturating_mul(Self::min_size(el) as u64);
        if need > left {
            return Err(format!(
                "the file is truncated: the header promises {} {} items (at least {need} bytes), \
                 but only {left} bytes follow",
                el.count, el.name
            ));
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), String> {
        let rest = &self.data[self.pos..];
        if rest.iter().any(|&b| !(b.is_ascii_whitespace() || b == 0)) {
            return Err(format!(
                "{} bytes of data after the last element: the header's counts do not match the body",
                rest.len()
            ));
        }
        Ok(())
    }

    fn max_instances(&self, el: &Element) -> usize {
        let left = self.data.len() - self.pos;
        let per = Self::min_size(el).max(1);
        (el.count as usize).min(left / per)
    }
}

pub(super) struct Ascii<'a> {
    pub(super) data: &'a [u8],
    pub(super) pos: usize,
}

impl<'a> Ascii<'a> {
    fn token(&mut self) -> Option<&'a [u8]> {
        let d = self.data;
        while self.pos < d.len() && d[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        if self.pos == d.len() {
            return None;
        }
        let start = self.pos;
        while self.pos < d.len() && !d[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        Some(&d[start..self.pos])
    }
}

impl Body for Ascii<'_> {
    fn scalar(&mut self, t: Scalar) -> Result<f64, String> {
        let tok = self
            .token()
            .ok_or("the file is truncated (it ends before the header's counts are met)")?;
        let s = std::str::from_utf8(tok).map_err(|_| "a value is not text".to_string())?;
        // str::parse is locale-independent: "1e-3" parses, "1,5" does not.
        if t.is_float() {
            return s
                .parse::<f64>()
                .map_err(|_| format!("malformed number '{s}'"));
        }
        let v: i64 = s
            .parse()
            .map_err(|_| format!("malformed integer '{s}' (type {t:?})"))?;
        let (lo, hi) = t.int_range();
        if v < lo || v > hi {
            return Err(format!("integer {v} does not fit its type {t:?}"));
        }
        Ok(v as f64)
    }

    fn check_room(&self, _el: &Element) -> Result<(), String> {
        Ok(())
    }

    fn finish(&mut self) -> Result<(), String> {
        match self.token() {
            None => Ok(()),
            Some(t) => Err(format!(
                "data after the last element ('{}'): the header's counts do not match the body",
                String::from_utf8_lossy(t)
            )),
        }
    }

    fn max_instances(&self, el: &Element) -> usize {
        // Every value takes at least one character and one separator.
        let left = self.data.len() - self.pos;
        let per = 2 * el.props.len().max(1);
        (el.count as usize).min(left / per + 1)
    }
}
