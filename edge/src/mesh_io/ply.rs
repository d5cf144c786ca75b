//! PLY (ascii, binary little- and big-endian): a small reader of the `vertex` positions and
//! the `face` index lists, skipping every other element and property.

use std::path::Path;

use byteorder::{BigEndian, ByteOrder, LittleEndian};

use super::{Format, Limits, MeshError, RawMesh};

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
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
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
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

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

#[derive(Debug)]
enum Property {
    Scalar {
        name: String,
        ty: Scalar,
    },
    List {
        name: String,
        count: Scalar,
        item: Scalar,
    },
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

/// Reads values of an element body in either encoding.
struct Values<'a> {
    encoding: Encoding,
    bytes: &'a [u8],
    pos: usize,
}

impl Values<'_> {
    fn next(&mut self, ty: Scalar) -> Result<f64, String> {
        match self.encoding {
            Encoding::Ascii => {
                let rest = &self.bytes[self.pos..];
                let start = rest
                    .iter()
                    .position(|b| !b.is_ascii_whitespace())
                    .ok_or("unexpected end of data")?;
                let len = rest[start..]
                    .iter()
                    .position(|b| b.is_ascii_whitespace())
                    .unwrap_or(rest.len() - start);
                let token = &rest[start..start + len];
                self.pos += start + len;
                let text = std::str::from_utf8(token).map_err(|_| "non-ASCII value")?;
                text.parse::<f64>()
                    .map_err(|_| format!("`{text}` is not a number"))
            }
            Encoding::Little => self.binary::<LittleEndian>(ty),
            Encoding::Big => self.binary::<BigEndian>(ty),
        }
    }

    fn binary<B: ByteOrder>(&mut self, ty: Scalar) -> Result<f64, String> {
        let b = self
            .bytes
            .get(self.pos..self.pos + ty.size())
            .ok_or("unexpected end of data")?;
        self.pos += ty.size();
        Ok(match ty {
            Scalar::I8 => f64::from(b[0] as i8),
            Scalar::U8 => f64::from(b[0]),
            Scalar::I16 => f64::from(B::read_i16(b)),
            Scalar::U16 => f64::from(B::read_u16(b)),
            Scalar::I32 => f64::from(B::read_i32(b)),
            Scalar::U32 => f64::from(B::read_u32(b)),
            Scalar::F32 => f64::from(B::read_f32(b)),
            Scalar::F64 => B::read_f64(b),
        })
    }

    /// A list length or a vertex index: a non-negative integer.
    fn index(&mut self, ty: Scalar) -> Result<u64, String> {
        let v = self.next(ty)?;
        if v >= 0.0 && v.fract() == 0.0 && v <= u64::MAX as f64 {
            Ok(v as u64)
        } else {
            Err(format!("{v} is not a non-negative integer"))
        }
    }
}

/// Why a PLY file was not read: invalid, or past a cap of [`Limits`].
enum PlyError {
    Parse(String),
    TooLarge(super::LimitExceeded),
}

impl From<String> for PlyError {
    fn from(reason: String) -> Self {
        PlyError::Parse(reason)
    }
}

impl From<&str> for PlyError {
    fn from(reason: &str) -> Self {
        PlyError::Parse(reason.to_owned())
    }
}

impl From<super::LimitExceeded> for PlyError {
    fn from(e: super::LimitExceeded) -> Self {
        PlyError::TooLarge(e)
    }
}

/// The `vertex` element's `x y z` and the `face` element's index lists, within `limits`.
pub(super) fn read(path: &Path, bytes: &[u8], limits: &Limits) -> Result<RawMesh, MeshError> {
    read_bytes(bytes, limits).map_err(|e| match e {
        PlyError::Parse(reason) => MeshError::parse(path, Format::Ply, reason),
        PlyError::TooLarge(e) => MeshError::too_large(path, Format::Ply, e),
    })
}

/// Checks the header's declared counts before any row is read: at most
/// [`Limits::max_elements`] elements, each with a property, the `vertex` and `face` counts
/// within the caps, and every row's smallest encoding (one byte a value in ascii, the fixed
/// sizes in binary) fitting the body, so a count cannot outrun the bytes.
fn check_counts(
    encoding: Encoding,
    elements: &[Element],
    body: &[u8],
    limits: &Limits,
) -> Result<(), PlyError> {
    Limits::check(
        "elements",
        elements.len() as u64,
        limits.max_elements as u64,
    )?;
    let mut least_bytes = 0u64;
    for element in elements {
        if element.properties.is_empty() {
            return Err(format!(
                "element `{}` ({} rows) has no property",
                element.name, element.count
            )
            .into());
        }
        let count = element.count as u64;
        match element.name.as_str() {
            "vertex" => Limits::check("vertices", count, limits.max_vertices)?,
            "face" => Limits::check("triangles", count, limits.max_triangles)?,
            _ => {}
        }
        let row: u64 = element
            .properties
            .iter()
            .map(|p| match (encoding, p) {
                (Encoding::Ascii, _) => 1,
                (_, Property::Scalar { ty, .. }) => ty.size() as u64,
                (_, Property::List { count, .. }) => count.size() as u64,
            })
            .sum();
        least_bytes = least_bytes.saturating_add(count.saturating_mul(row));
    }
    if least_bytes > body.len() as u64 {
        return Err(format!(
            "the header declares rows of at least {least_bytes} bytes; the body has {}",
            body.len()
        )
        .into());
    }
    Ok(())
}

fn read_bytes(bytes: &[u8], limits: &Limits) -> Result<RawMesh, PlyError> {
    let (encoding, elements, body) = header(bytes)?;
    check_counts(encoding, &elements, body, limits)?;
    let mut values = Values {
        encoding,
        bytes: body,
        pos: 0,
    };
    let mut raw = RawMesh::default();
    let mut corners = Vec::new();
    for element in &elements {
        let role = match element.name.as_str() {
            "vertex" => Role::Vertex(xyz_slots(element)?),
            "face" => Role::Face(
                element
                    .properties
                    .iter()
                    .position(|p| {
                        matches!(p, Property::List { name, .. }
                            if name == "vertex_indices" || name == "vertex_index")
                    })
                    .ok_or("the face element has no vertex_indices list")?,
            ),
            _ => Role::Skip,
        };
        for row in 0..element.count {
            let mut xyz = [0.0; 3];
            for (k, property) in element.properties.iter().enumerate() {
                match property {
                    Property::Scalar { ty, .. } => {
                        let v = values.next(*ty)?;
                        if let Role::Vertex(slots) = &role
                            && let Some(axis) = slots.iter().position(|&s| s == k)
                        {
                            xyz[axis] = v;
                        }
                    }
                    Property::List { count, item, .. } => {
                        let n = values.index(*count)?;
                        let wanted = matches!(role, Role::Face(f) if f == k);
                        corners.clear();
                        for _ in 0..n {
                            if wanted {
                                corners.push(values.index(*item)?);
                            } else {
                                values.next(*item)?;
                            }
                        }
                        if wanted {
                            if corners.len() < 3 {
                                return Err(
                                    format!("face {row} has {} corners", corners.len()).into()
                                );
                            }
                            raw.push_polygon(&corners, limits)?;
                        }
                    }
                }
            }
            if matches!(role, Role::Vertex(_)) {
                raw.check_growth(1, 0, limits)?;
                raw.positions.push(xyz);
            }
        }
    }
    Ok(raw)
}

enum Role {
    /// Property indices of x, y and z.
    Vertex([usize; 3]),
    /// Property index of the corner list.
    Face(usize),
    Skip,
}

fn xyz_slots(element: &Element) -> Result<[usize; 3], String> {
    let slot = |axis: &str| {
        element
            .properties
            .iter()
            .position(|p| matches!(p, Property::Scalar { name, .. } if name == axis))
            .ok_or_else(|| format!("the vertex element has no scalar `{axis}`"))
    };
    Ok([slot("x")?, slot("y")?, slot("z")?])
}

/// Parses the header; returns the encoding, the elements and the body's bytes.
fn header(bytes: &[u8]) -> Result<(Encoding, Vec<Element>, &[u8]), String> {
    const END: &[u8] = b"end_header";
    let end = bytes
        .windows(END.len())
        .position(|w| w == END)
        .ok_or("no end_header")?;
    let mut body_start = end + END.len();
    // The header ends with the line break after `end_header` (`\n` or `\r\n`).
    if bytes.get(body_start) == Some(&b'\r') {
        body_start += 1;
    }
    if bytes.get(body_start) == Some(&b'\n') {
        body_start += 1;
    }
    let text = std::str::from_utf8(&bytes[..end]).map_err(|_| "header is not ASCII")?;
    let mut lines = text.lines().map(str::trim);
    if lines.next() != Some("ply") {
        return Err("missing the `ply` magic".into());
    }
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    for line in lines {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            [] | ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, _version] => {
                encoding = Some(match *f {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Little,
                    "binary_big_endian" => Encoding::Big,
                    other => return Err(format!("unknown format `{other}`")),
                });
            }
            ["element", name, count] => elements.push(Element {
                name: (*name).to_owned(),
                count: count
                    .parse()
                    .map_err(|_| format!("element `{name}` count `{count}`"))?,
                properties: Vec::new(),
            }),
            ["property", "list", count, item, name] => {
                let element = elements.last_mut().ok_or("property before any element")?;
                element.properties.push(Property::List {
                    name: (*name).to_owned(),
                    count: Scalar::parse(count).ok_or_else(|| format!("type `{count}`"))?,
                    item: Scalar::parse(item).ok_or_else(|| format!("type `{item}`"))?,
                });
            }
            ["property", ty, name] => {
                let element = elements.last_mut().ok_or("property before any element")?;
                element.properties.push(Property::Scalar {
                    name: (*name).to_owned(),
                    ty: Scalar::parse(ty).ok_or_else(|| format!("type `{ty}`"))?,
                });
            }
            _ => return Err(format!("header line `{line}`")),
        }
    }
    let encoding = encoding.ok_or("no format line")?;
    Ok((encoding, elements, &bytes[body_start..]))
}
