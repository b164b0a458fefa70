//! Stanford PLY triangle meshes: reading (ASCII, binary little- and big-endian) and writing
//! (binary little-endian).
//!
//! A small reader of its own rather than `ply-rs`: that crate has had no release since 2020,
//! its maintained fork needs a newer Rust than the project's, and neither reports where in a
//! file an error is, which wisp's messages must (the line in ASCII files; the element's header
//! line, the record and the byte offset in binary ones).
//!
//! Read: `vertex` properties `x`, `y`, `z` (any scalar type) and optionally `nx`, `ny`, `nz`;
//! `face` lists `vertex_indices` or `vertex_index` (any integer types), triangulated as a fan
//! (0, i, i+1), as Mitsuba does. Other properties and elements are read and ignored.

use anyhow::{anyhow, bail, Context, Result};
use glam::{Vec2, Vec3};
use std::path::Path;

/// A mesh read from a PLY file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlyMesh {
    /// Vertex positions (doubles rounded to f32), all finite.
    pub positions: Vec<Vec3>,
    /// Per-vertex normals, when the file has `nx`, `ny`, `nz`.
    pub normals: Option<Vec<Vec3>>,
    /// Per-vertex texture coordinates, when the file has `u`, `v` (or `s`, `t`, or
    /// `texture_u`, `texture_v`), as written.
    pub uvs: Option<Vec<Vec2>>,
    /// Triangles (polygons fanned), indices checked against `positions`.
    pub triangles: Vec<[u32; 3]>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Format {
    Ascii,
    LittleEndian,
    BigEndian,
}

#[derive(Clone, Copy, Debug, PartialEq)]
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
    fn parse(name: &str) -> Option<Scalar> {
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

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }
}

#[derive(Clone, Debug)]
enum Property {
    Scalar(String, Scalar),
    /// Name, count type, item type.
    List(String, Scalar, Scalar),
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: u64,
    /// Header line of the `element` statement, for messages about its records.
    line: usize,
    properties: Vec<Property>,
}

/// The records of the body, read as f64 values (exact for every PLY type but 64-bit integers,
/// which PLY does not have).
trait Body {
    /// The next value of type `t`; `what` names it for messages.
    fn next(&mut self, t: Scalar, what: &dyn Fn() -> String) -> Result<f64>;
    /// Where the next value is, to follow the file's name in messages: ":N" (its line) or
    /// " (byte N)".
    fn at(&mut self) -> String;
}

struct AsciiBody<'a> {
    tokens: std::iter::Peekable<Box<dyn Iterator<Item = (usize, &'a str)> + 'a>>,
    label: &'a str,
    line: usize,
}

impl Body for AsciiBody<'_> {
    fn next(&mut self, t: Scalar, what: &dyn Fn() -> String) -> Result<f64> {
        let label = self.label;
        let Some((line, word)) = self.tokens.next() else {
            bail!("{label}:{}: the file ends before {}", self.line, what());
        };
        self.line = line;
        let value = if t.is_integer() {
            word.parse::<i64>().ok().map(|v| v as f64)
        } else {
            word.parse::<f64>().ok()
        };
        let value = value.ok_or_else(|| {
            anyhow!(
                "{label}:{line}: '{word}' is not a number of type {t:?} ({})",
                what()
            )
        })?;
        if !in_range(value, t) {
            bail!(
                "{label}:{line}: {value} does not fit type {t:?} ({})",
                what()
            );
        }
        Ok(value)
    }

    fn at(&mut self) -> String {
        let line = self.tokens.peek().map_or(self.line, |&(l, _)| l);
        format!(":{line}")
    }
}

fn in_range(v: f64, t: Scalar) -> bool {
    let (lo, hi) = match t {
        Scalar::I8 => (i8::MIN as f64, i8::MAX as f64),
        Scalar::U8 => (0.0, u8::MAX as f64),
        Scalar::I16 => (i16::MIN as f64, i16::MAX as f64),
        Scalar::U16 => (0.0, u16::MAX as f64),
        Scalar::I32 => (i32::MIN as f64, i32::MAX as f64),
        Scalar::U32 => (0.0, u32::MAX as f64),
        // Non-finite floats are refused where they are used, with the property's name.
        Scalar::F32 | Scalar::F64 => return true,
    };
    v >= lo && v <= hi
}

struct BinaryBody<'a> {
    data: &'a [u8],
    pos: usize,
    /// Offset of the body in the file, so that messages give file offsets.
    base: usize,
    big_endian: bool,
    label: &'a str,
}

impl Body for BinaryBody<'_> {
    fn next(&mut self, t: Scalar, what: &dyn Fn() -> String) -> Result<f64> {
        let n = t.size();
        let Some(bytes) = self.data.get(self.pos..self.pos + n) else {
            bail!(
                "{}: the file ends at byte {} before {}",
                self.label,
                self.base + self.data.len(),
                what()
            );
        };
        self.pos += n;
        let mut b = [0u8; 8];
        b[..n].copy_from_slice(bytes);
        if self.big_endian {
            b[..n].reverse();
        }
        Ok(match t {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(b),
        })
    }

    fn at(&mut self) -> String {
        format!(" (byte {})", self.base + self.pos)
    }
}

/// Reads a PLY file.
pub fn read_ply(path: &Path) -> Result<PlyMesh> {
    let label = path.display().to_string();
    let data = crate::input::read(path)?;
    parse_ply(&data, &label)
}

/// Parses the bytes of a PLY file; `label` names it in messages.
pub fn parse_ply(data: &[u8], label: &str) -> Result<PlyMesh> {
    // The header is ASCII lines up to and including `end_header`.
    let mut pos = 0;
    let mut line_no = 0;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let Some(len) = data[pos..].iter().position(|&b| b == b'\n') else {
            bail!("{label}: the header has no end_header line");
        };
        let raw = &data[pos..pos + len];
        pos += len + 1;
        line_no += 1;
        let line = std::str::from_utf8(raw)
            .map_err(|_| anyhow!("{label}:{line_no}: the header line is not text"))?
            .trim_end_matches('\r');
        let words: Vec<&str> = line.split_whitespace().collect();
        if line_no == 1 {
            if words != ["ply"] {
                bail!("{label}:1: not a PLY file (the first line must be 'ply')");
            }
            continue;
        }
        match words.as_slice() {
            [] => {}
            ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, version] => {
                if *version != "1.0" {
                    bail!("{label}:{line_no}: PLY version {version} (wisp reads 1.0)");
                }
                format = Some(match *f {
                    "ascii" => Format::Ascii,
                    "binary_little_endian" => Format::LittleEndian,
                    "binary_big_endian" => Format::BigEndian,
                    other => bail!("{label}:{line_no}: unknown PLY format '{other}'"),
                });
            }
            ["element", name, count] => {
                let count = count.parse::<u64>().map_err(|_| {
                    anyhow!("{label}:{line_no}: element count '{count}' is not a whole number")
                })?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    line: line_no,
                    properties: Vec::new(),
                });
            }
            ["property", "list", count_t, item_t, name] => {
                let element = elements
                    .last_mut()
                    .ok_or_else(|| anyhow!("{label}:{line_no}: a property before any element"))?;
                let scalar = |t: &str| {
                    Scalar::parse(t)
                        .ok_or_else(|| anyhow!("{label}:{line_no}: unknown PLY type '{t}'"))
                };
                let (c, i) = (scalar(count_t)?, scalar(item_t)?);
                if !c.is_integer() {
                    bail!(
                        "{label}:{line_no}: a list count must have an integer type, not {count_t}"
                    );
                }
                element
                    .properties
                    .push(Property::List(name.to_string(), c, i));
            }
            ["property", t, name] => {
                let element = elements
                    .last_mut()
                    .ok_or_else(|| anyhow!("{label}:{line_no}: a property before any element"))?;
                let t = Scalar::parse(t)
                    .ok_or_else(|| anyhow!("{label}:{line_no}: unknown PLY type '{t}'"))?;
                element
                    .properties
                    .push(Property::Scalar(name.to_string(), t));
            }
            ["end_header"] => break,
            _ => bail!("{label}:{line_no}: cannot read the header line '{line}'"),
        }
    }
    let format = format.ok_or_else(|| anyhow!("{label}: the header has no format line"))?;
    let body = &data[pos..];
    let text;
    let mut reader: Box<dyn Body + '_> = match format {
        Format::Ascii => {
            text = std::str::from_utf8(body)
                .map_err(|_| anyhow!("{label}: the ASCII body is not text"))?;
            let first = line_no + 1;
            let tokens: Box<dyn Iterator<Item = (usize, &str)>> = Box::new(
                text.lines()
                    .enumerate()
                    .flat_map(move |(i, l)| l.split_whitespace().map(move |w| (first + i, w))),
            );
            Box::new(AsciiBody {
                tokens: tokens.peekable(),
                label,
                line: line_no,
            })
        }
        Format::LittleEndian | Format::BigEndian => Box::new(BinaryBody {
            data: body,
            pos: 0,
            base: pos,
            big_endian: format == Format::BigEndian,
            label,
        }),
    };

    let mut mesh = PlyMesh::default();
    let mut vertex_count = None;
    let mut faces: Vec<(u64, String, Vec<f64>)> = Vec::new();
    for element in &elements {
        let find = |n: &str| {
            element
                .properties
                .iter()
                .position(|p| matches!(p, Property::Scalar(name, _) if name == n))
        };
        let is_vertex = element.name == "vertex";
        let is_face = element.name == "face";
        let xyz = [find("x"), find("y"), find("z")];
        let nxyz = [find("nx"), find("ny"), find("nz")];
        let uv = [["u", "v"], ["s", "t"], ["texture_u", "texture_v"]]
            .iter()
            .map(|[a, b]| [find(a), find(b)])
            .find(|p| p.iter().all(Option::is_some))
            .unwrap_or([None, None]);
        if is_vertex {
            if xyz.iter().any(|p| p.is_none()) {
                bail!(
                    "{label}:{}: element vertex needs properties x, y and z",
                    element.line
                );
            }
            vertex_count = Some(element.count);
            if nxyz.iter().all(|p| p.is_some()) {
                mesh.normals = Some(Vec::new());
            }
            if uv.iter().all(|p| p.is_some()) {
                mesh.uvs = Some(Vec::new());
            }
        }
        let face_list = element.properties.iter().position(|p| {
            matches!(p, Property::List(name, _, _) if name == "vertex_indices" || name == "vertex_index")
        });
        if is_face && face_list.is_none() {
            bail!(
                "{label}:{}: element face needs a list property vertex_indices",
                element.line
            );
        }
        // Records without properties take no bytes: a count of 1e18 of them would only spin.
        if element.properties.is_empty() {
            continue;
        }
        // Lengths are not trusted for allocation: a count of 1e18 must fail at the file's end.
        for record in 0..element.count {
            let mut values = [0.0f64; 8];
            let start = if is_vertex {
                reader.at()
            } else {
                String::new()
            };
            for (k, property) in element.properties.iter().enumerate() {
                let what = || {
                    format!(
                        "{} {record} of the element on line {}",
                        element.name, element.line
                    )
                };
                match property {
                    Property::Scalar(name, t) => {
                        let v = reader.next(*t, &|| format!("property {name} of {}", what()))?;
                        if is_vertex {
                            if let Some(slot) = xyz
                                .iter()
                                .chain(&nxyz)
                                .chain(&uv)
                                .position(|&p| p == Some(k))
                            {
                                values[slot] = v;
                            }
                        }
                    }
                    Property::List(name, count_t, item_t) => {
                        let at = reader.at();
                        let n = reader.next(*count_t, &|| {
                            format!("the length of list {name} of {}", what())
                        })?;
                        if n < 0.0 {
                            bail!(
                                "{label}{at}: list {name} of {} has a negative length {n}",
                                what()
                            );
                        }
                        let mut items = Vec::new();
                        for _ in 0..n as u64 {
                            items.push(reader.next(*item_t, &|| {
                                format!("an item of list {name} of {}", what())
                            })?);
                        }
                        if is_face && Some(k) == face_list {
                            if !item_t.is_integer() {
                                bail!(
                                    "{label}:{}: face indices must have an integer type",
                                    element.line
                                );
                            }
                            faces.push((record, at, items));
                        }
                    }
                }
            }
            if is_vertex {
                let p = [values[0], values[1], values[2]].map(|v| v as f32);
                if !p.iter().all(|c| c.is_finite()) {
                    bail!("{label}{start}: vertex {record} has a non-finite position {p:?}");
                }
                mesh.positions.push(Vec3::from_array(p));
                if let Some(normals) = &mut mesh.normals {
                    normals.push(Vec3::new(
                        values[3] as f32,
                        values[4] as f32,
                        values[5] as f32,
                    ));
                }
                if let Some(uvs) = &mut mesh.uvs {
                    let t = Vec2::new(values[6] as f32, values[7] as f32);
                    if !t.is_finite() {
                        bail!("{label}{start}: vertex {record} has non-finite texture coordinates");
                    }
                    uvs.push(t);
                }
            }
        }
    }
    let vertex_count =
        vertex_count.ok_or_else(|| anyhow!("{label}: the file has no vertex element"))?;
    for (record, at, items) in faces {
        if items.len() < 3 {
            bail!(
                "{label}{at}: face {record} has {} vertices (at least 3 needed)",
                items.len()
            );
        }
        if let Some(bad) = items
            .iter()
            .find(|&&i| !(i >= 0.0 && (i as u64) < vertex_count))
        {
            bail!(
                "{label}{at}: face {record} has vertex index {bad}, out of range \
                 (the file has {vertex_count} vertices)"
            );
        }
        let idx: Vec<u32> = items.iter().map(|&i| i as u32).collect();
        for k in 1..idx.len() - 1 {
            mesh.triangles.push([idx[0], idx[k], idx[k + 1]]);
        }
    }
    Ok(mesh)
}

/// Writes a binary little-endian PLY of float positions and int triangles (exact f32 values,
/// so that a mesh written and read back has the same bits).
pub fn write_ply(path: &Path, positions: &[Vec3], triangles: &[[u32; 3]]) -> Result<()> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by wisp\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        positions.len(),
        triangles.len()
    )
    .into_bytes();
    out.reserve(positions.len() * 12 + triangles.len() * 13);
    for p in positions {
        for c in p.to_array() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in triangles {
        out.push(3);
        for &i in t {
            out.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    std::fs::write(path, out).with_context(|| format!("{}: cannot write", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    const QUAD_ASCII: &str = "ply\nformat ascii 1.0\ncomment a unit quad\nelement vertex 4\n\
        property float x\nproperty float y\nproperty float z\nelement face 1\n\
        property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";

    #[test]
    fn ascii_quad_is_fanned() {
        let m = parse_ply(QUAD_ASCII.as_bytes(), "q.ply").unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.positions[2], Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert!(m.normals.is_none());
    }

    #[test]
    fn binary_round_trip_keeps_bits() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.ply");
        let positions = vec![
            Vec3::new(0.1, -3.0e-7, 1e10),
            Vec3::new(f32::MIN_POSITIVE, 2.0, 3.0),
            Vec3::new(-1.0, 0.3333333, 7.0),
        ];
        write_ply(&path, &positions, &[[2, 0, 1]]).unwrap();
        let m = read_ply(&path).unwrap();
        assert_eq!(m.positions, positions);
        assert_eq!(m.triangles, vec![[2, 0, 1]]);
    }

    #[test]
    fn big_endian_doubles_and_normals() {
        let mut data = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double x\n\
            property double y\nproperty double z\nproperty float nx\nproperty float ny\n\
            property float nz\nelement face 1\nproperty list uint8 uint32 vertex_index\nend_header\n"
            .to_vec();
        for v in [[0.0f64, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
            for c in v {
                data.extend_from_slice(&c.to_be_bytes());
            }
            for c in [0.0f32, 0.0, 1.0] {
                data.extend_from_slice(&c.to_be_bytes());
            }
        }
        data.push(3);
        for i in [0u32, 1, 2] {
            data.extend_from_slice(&i.to_be_bytes());
        }
        let m = parse_ply(&data, "be.ply").unwrap();
        assert_eq!(m.positions[1], Vec3::X);
        assert_eq!(m.normals.unwrap()[2], Vec3::Z);
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
    }

    #[test]
    fn out_of_range_index_names_the_line() {
        let bad = QUAD_ASCII.replace("4 0 1 2 3", "3 0 1 4");
        let e = parse_ply(bad.as_bytes(), "q.ply").unwrap_err().to_string();
        assert!(e.contains("q.ply:15:") && e.contains("index 4"), "{e}");
    }

    #[test]
    fn truncated_and_malformed_files_are_refused() {
        let cut = &QUAD_ASCII[..QUAD_ASCII.len() - 6];
        let e = parse_ply(cut.as_bytes(), "q.ply").unwrap_err().to_string();
        assert!(e.contains("ends before"), "{e}");
        let e = parse_ply(b"plx\n", "q.ply").unwrap_err().to_string();
        assert!(e.contains("not a PLY file"), "{e}");
        let huge = QUAD_ASCII.replace("element face 1", "element face 18446744073709551615");
        assert!(parse_ply(huge.as_bytes(), "q.ply").is_err());
        let empty = QUAD_ASCII.replace(
            "element face 1",
            "element nothing 18446744073709551615\nelement face 1",
        );
        assert_eq!(
            parse_ply(empty.as_bytes(), "q.ply")
                .unwrap()
                .triangles
                .len(),
            2
        );
        let word = QUAD_ASCII.replace("1 1 0", "1 x 0");
        let e = parse_ply(word.as_bytes(), "q.ply").unwrap_err().to_string();
        assert!(e.contains("q.ply:13:") && e.contains("'x'"), "{e}");
    }
}
