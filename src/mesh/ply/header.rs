//! The PLY header: encoding, elements and their property layouts.

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    pub(super) fn from_name(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    pub(super) fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    pub(super) fn is_float(self) -> bool {
        matches!(self, Scalar::F32 | Scalar::F64)
    }

    pub(super) fn int_range(self) -> (i64, i64) {
        match self {
            Scalar::I8 => (i8::MIN as i64, i8::MAX as i64),
            Scalar::U8 => (0, u8::MAX as i64),
            Scalar::I16 => (i16::MIN as i64, i16::MAX as i64),
            Scalar::U16 => (0, u16::MAX as i64),
            Scalar::I32 => (i32::MIN as i64, i32::MAX as i64),
            Scalar::U32 => (0, u32::MAX as i64),
            Scalar::F32 | Scalar::F64 => (i64::MIN, i64::MAX),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug)]
pub(super) struct Property {
    pub(super) name: String,
    pub(super) kind: Kind,
}

#[derive(Debug)]
pub(super) struct Element {
    pub(super) name: String,
    pub(super) count: u64,
    pub(super) props: Vec<Property>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Encoding {
    Ascii,
    LittleEndian,
    BigEndian,
}

pub(super) struct Header {
    pub(super) encoding: Encoding,
    pub(super) elements: Vec<Element>,
    pub(super) data_start: usize,
}

/// The header may end its lines with `\n`, `\r\n` or `\r`; the `ply` line shows which, and
/// that decides where a binary body starts after `end_header`.
pub(super) fn parse_header(bytes: &[u8]) -> Result<Header, String> {
    let style: &[u8] = if bytes.starts_with(b"ply\r\n") {
        b"\r\n"
    } else if bytes.starts_with(b"ply\n") {
        b"\n"
    } else if bytes.starts_with(b"ply\r") {
        b"\r"
    } else {
        return Err("not a PLY file (it does not start with a 'ply' line)".into());
    };
    let mut pos = 3 + style.len();
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let rest = &bytes[pos..];
        let len = rest
            .iter()
            .position(|&b| b == b'\n' || b == b'\r')
            .ok_or("the header has no 'end_header' line")?;
        let line = std::str::from_utf8(&rest[..len])
            .map_err(|_| "the header contains bytes that are not text".to_string())?;
        let term = &rest[len..];
        let term_len = if style == b"\r" {
            1
        } else if term.starts_with(b"\r\n") {
            2
        } else {
            1
        };
        pos += len + term_len;
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.first().copied() {
            None | Some("comment") | Some("obj_info") => {}
            Some("end_header") => break,
            Some("format") => {
                if words.len() != 3 {
                    return Err(format!("malformed header line '{line}'"));
                }
                encoding = Some(match words[1] {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::LittleEndian,
                    "binary_big_endian" => Encoding::BigEndian,
                    f => return Err(format!("unknown PLY format '{f}'")),
                });
            }
            Some("element") => {
                if words.len() != 3 {
                    return Err(format!("malformed header line '{line}'"));
                }
                if words[2].starts_with('-') {
                    return Err(format!("element {} has a negative count", words[1]));
                }
                let count: u64 = words[2]
                    .parse()
                    .map_err(|_| format!("element {}: malformed count '{}'", words[1], words[2]))?;
                elements.push(Element {
                    name: words[1].to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| format!("property before any element: '{line}'"))?;
                let ty = |s: &str| {
                    Scalar::from_name(s).ok_or_else(|| format!("unknown property type '{s}'"))
                };
                let (kind, name) = match words.as_slice() {
                    ["property", "list", c, i, name] => (
                        Kind::List {
                            count: ty(c)?,
                            item: ty(i)?,
                        },
                        name,
                    ),
                    ["property", t, name] if *t != "list" => (Kind::Scalar(ty(t)?), name),
                    _ => return Err(format!("malformed header line '{line}'")),
                };
                if let Kind::List { count, .. } = kind {
                    if count.is_float() {
                        return Err(format!("list {name} has a non-integer count type"));
                    }
                }
                el.props.push(Property {
                    name: name.to_string(),
                    kind,
                });
            }
            Some(w) => return Err(format!("unknown header keyword '{w}'")),
        }
    }
    let encoding = encoding.ok_or("the header has no 'format' line")?;
    Ok(Header {
        encoding,
        elements,
        data_start: pos,
    })
}
