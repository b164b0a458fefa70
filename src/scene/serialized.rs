//! Mitsuba's `.serialized` triangle meshes (format versions 3 and 4), as Mitsuba 3's
//! `serialized` shape reads them.
//!
//! Layout (little-endian): each shape is the uncompressed header `u16 0x041C`, `u16 version`,
//! then one zlib stream holding `u32 flags`, in version 4 a NUL-terminated name, `u64` vertex
//! and triangle counts, the positions, the normals (flag `0x0001`), the texture coordinates
//! (`0x0002`) and the colours (`0x0008`) as `f32` (`0x1000`, also the default) or `f64`
//! (`0x2000`), and `u32` vertex indices. Shapes are concatenated; the file ends with the byte
//! offset of each shape (`u64` in version 4, `u32` in version 3) and then their number (`u32`).
//!
//! Every count is checked against what the file can hold before anything of that size is
//! allocated: a zlib stream expands at most 1032 times, and the mesh data is read as far as the
//! stream goes, so a lying header costs an error, never memory.

use anyhow::{anyhow, bail, Result};
use glam::{Vec2, Vec3};
use std::io::Read;
use std::path::Path;

/// The format identifier every shape's header starts with.
pub const FORMAT_ID: u16 = 0x041C;

/// Per-shape flags.
pub mod flags {
    /// The shape has per-vertex normals.
    pub const NORMALS: u32 = 0x0001;
    /// The shape has per-vertex texture coordinates.
    pub const TEXCOORDS: u32 = 0x0002;
    /// The shape has per-vertex colours (read past; wisp has no use for them).
    pub const COLORS: u32 = 0x0008;
    /// The writer asked for face normals. Mitsuba 3 does not act on it (only the shape's
    /// `face_normals` property does), and neither does wisp.
    pub const FACE_NORMALS: u32 = 0x0010;
    /// Floating-point data in single precision.
    pub const SINGLE: u32 = 0x1000;
    /// Floating-point data in double precision.
    pub const DOUBLE: u32 = 0x2000;
}

/// The largest factor by which DEFLATE expands data (zlib's documented limit is 1032:1).
const MAX_RATIO: u64 = 1032;

/// Longest shape name read (Mitsuba's are file or object names).
const MAX_NAME: usize = 1 << 16;

/// One shape of a `.serialized` file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SerializedMesh {
    /// The shape's name (version 4; empty in version 3).
    pub name: String,
    /// The flags word as stored.
    pub flags: u32,
    /// Vertex positions (doubles rounded to f32), all finite.
    pub positions: Vec<Vec3>,
    /// Per-vertex normals as stored, when the shape has them.
    pub normals: Option<Vec<Vec3>>,
    /// Per-vertex texture coordinates as stored (not flipped), when the shape has them.
    pub uvs: Option<Vec<Vec2>>,
    /// Triangles, indices checked against `positions`.
    pub triangles: Vec<[u32; 3]>,
}

/// Reads shape `shape_index` of the `.serialized` file at `path`.
pub fn read_serialized(path: &Path, shape_index: u32) -> Result<SerializedMesh> {
    let label = path.display().to_string();
    let bytes = crate::input::read(path)?;
    parse_serialized(&bytes, &label, shape_index)
}

/// Parses shape `shape_index` of the bytes of a `.serialized` file; `label` names the file in
/// errors.
pub fn parse_serialized(bytes: &[u8], label: &str, shape_index: u32) -> Result<SerializedMesh> {
    let u16_at = |at: usize| u16::from_le_bytes([bytes[at], bytes[at + 1]]);
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    let u64_at = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap());
    if bytes.len() < 4 {
        bail!(
            "{label}: {} bytes, too short for a serialized mesh header",
            bytes.len()
        );
    }
    let version = header(bytes, 0, label)?;
    // Where the shape's header starts, and where its compressed data must end.
    let (start, end) = if shape_index == 0 {
        (0, bytes.len())
    } else {
        if bytes.len() < 8 {
            bail!("{label}: shape {shape_index} asked for, but the file has no shape dictionary");
        }
        let count = u32_at(bytes.len() - 4);
        let entry = if version == 4 { 8 } else { 4 };
        let dictionary = (count as usize)
            .checked_mul(entry)
            .and_then(|d| d.checked_add(4))
            .filter(|&d| d + 4 <= bytes.len())
            .ok_or_else(|| {
                anyhow!(
                    "{label}: the end-of-file dictionary claims {count} shapes, more than the \
                     file's {} bytes can hold",
                    bytes.len()
                )
            })?;
        if shape_index >= count {
            bail!(
                "{label}: shape_index {shape_index} is out of range (the file has {count} \
                 shape{})",
                if count == 1 { "" } else { "s" }
            );
        }
        let at = bytes.len() - 4 - entry * (count - shape_index) as usize;
        let offset = if version == 4 {
            u64_at(at)
        } else {
            u32_at(at) as u64
        };
        let data_end = bytes.len() - dictionary;
        if offset.checked_add(4).is_none_or(|o| o > data_end as u64) {
            bail!(
                "{label}: shape {shape_index} starts at byte {offset}, past the shapes' data \
                 ({data_end} bytes)"
            );
        }
        let offset = offset as usize;
        if header(bytes, offset, label)? != version {
            bail!(
                "{label}: shape {shape_index} (byte {offset}) has version {}, the file's first \
                 shape {version}",
                u16_at(offset + 2)
            );
        }
        (offset, data_end)
    };
    let compressed = &bytes[start + 4..end];
    let mut z = flate2::read::ZlibDecoder::new(compressed);
    let what = format!("{label}: shape {shape_index} (byte {start})");
    let mut fixed = |n: usize, field: &str| -> Result<Vec<u8>> {
        let mut buf = vec![0; n];
        z.read_exact(&mut buf)
            .map_err(|e| stream_error(&what, field, e))?;
        Ok(buf)
    };
    let flags = u32::from_le_bytes(fixed(4, "the flags")?.try_into().unwrap());
    let double = match (flags & flags::SINGLE != 0, flags & flags::DOUBLE != 0) {
        (true, true) => bail!("{what}: flags 0x{flags:04X} claim both single and double precision"),
        (_, d) => d,
    };
    let mut name = Vec::new();
    if version == 4 {
        loop {
            let c = fixed(1, "the name")?[0];
            if c == 0 {
                break;
            }
            if name.len() == MAX_NAME {
                bail!("{what}: the shape's name runs past {MAX_NAME} bytes without its NUL");
            }
            name.push(c);
        }
    }
    let counts = fixed(16, "the vertex and triangle counts")?;
    let vertices = u64::from_le_bytes(counts[..8].try_into().unwrap());
    let triangles = u64::from_le_bytes(counts[8..].try_into().unwrap());
    if vertices > u32::MAX as u64 {
        bail!("{what}: {vertices} vertices, more than wisp's 32-bit indices address");
    }
    let float = if double { 8 } else { 4 };
    let per_vertex = float
        * (3 + 3 * u64::from(flags & flags::NORMALS != 0)
            + 2 * u64::from(flags & flags::TEXCOORDS != 0)
            + 3 * u64::from(flags & flags::COLORS != 0));
    let needed = (vertices as u128) * (per_vertex as u128) + (triangles as u128) * 12;
    let room = (compressed.len() as u128) * (MAX_RATIO as u128);
    if needed > room {
        bail!(
            "{what}: claims {vertices} vertices and {triangles} triangles ({needed} bytes), more \
             than its {} compressed bytes can hold",
            compressed.len()
        );
    }
    let needed = needed as u64;
    let mut data = Vec::new();
    (&mut z)
        .take(needed)
        .read_to_end(&mut data)
        .map_err(|e| stream_error(&what, "the mesh data", e))?;
    if (data.len() as u64) < needed {
        bail!(
            "{what}: the compressed stream ends after {} of the {needed} bytes of mesh data its \
             counts call for (truncated)",
            data.len()
        );
    }
    let n = vertices as usize;
    let mut rest = &data[..];
    let mut floats = |count: usize| -> Vec<f32> {
        let (head, tail) = rest.split_at(count * float as usize);
        rest = tail;
        if double {
            head.chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().unwrap()) as f32)
                .collect()
        } else {
            head.chunks_exact(4)
                .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
                .collect()
        }
    };
    let positions: Vec<Vec3> = floats(3 * n)
        .chunks_exact(3)
        .map(Vec3::from_slice)
        .collect();
    if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
        bail!(
            "{what}: vertex {i} is {} (not finite{})",
            positions[i],
            if double { " as f32" } else { "" }
        );
    }
    let normals = (flags & flags::NORMALS != 0).then(|| {
        floats(3 * n)
            .chunks_exact(3)
            .map(Vec3::from_slice)
            .collect::<Vec<_>>()
    });
    let uvs = (flags & flags::TEXCOORDS != 0).then(|| {
        floats(2 * n)
            .chunks_exact(2)
            .map(Vec2::from_slice)
            .collect::<Vec<_>>()
    });
    if let Some(i) = uvs
        .as_ref()
        .and_then(|t| t.iter().position(|t| !t.is_finite()))
    {
        bail!("{what}: texture coordinate {i} is not finite");
    }
    if flags & flags::COLORS != 0 {
        floats(3 * n);
    }
    let mut tris = Vec::with_capacity(triangles as usize);
    for (t, b) in rest.chunks_exact(12).enumerate() {
        let tri = [0, 4, 8].map(|k| u32::from_le_bytes(b[k..k + 4].try_into().unwrap()));
        if let Some(&i) = tri.iter().find(|&&i| i as u64 >= vertices) {
            bail!("{what}: triangle {t} has vertex index {i}, out of range ({vertices} vertices)");
        }
        tris.push(tri);
    }
    Ok(SerializedMesh {
        name: String::from_utf8_lossy(&name).into_owned(),
        flags,
        positions,
        normals,
        uvs,
        triangles: tris,
    })
}

/// Checks the shape header at `at`; returns its version.
fn header(bytes: &[u8], at: usize, label: &str) -> Result<u16> {
    let format = u16::from_le_bytes([bytes[at], bytes[at + 1]]);
    let version = u16::from_le_bytes([bytes[at + 2], bytes[at + 3]]);
    if format != FORMAT_ID {
        bail!(
            "{label}: byte {at}: format id 0x{format:04X}, not a Mitsuba serialized mesh \
             (0x{FORMAT_ID:04X})"
        );
    }
    if version != 3 && version != 4 {
        bail!("{label}: byte {at}: format version {version}; wisp reads versions 3 and 4");
    }
    Ok(version)
}

fn stream_error(what: &str, field: &str, e: std::io::Error) -> anyhow::Error {
    if e.kind() == std::io::ErrorKind::UnexpectedEof {
        anyhow!("{what}: the compressed stream ends in {field} (truncated)")
    } else {
        anyhow!("{what}: corrupt zlib stream in {field}: {e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flate2::{write::ZlibEncoder, Compression};
    use std::io::Write;

    /// One shape as Mitsuba writes it: header, then a zlib stream of the mesh.
    pub(crate) struct Shape<'a> {
        pub name: &'a str,
        pub positions: &'a [[f64; 3]],
        pub normals: Option<&'a [[f64; 3]]>,
        pub uvs: Option<&'a [[f64; 2]]>,
        pub colors: bool,
        pub tris: &'a [[u32; 3]],
        pub double: bool,
    }

    fn encode_shape(s: &Shape, version: u16) -> Vec<u8> {
        compress(&payload(s, version), version)
    }

    /// A shape's header and its zlib stream of `raw`.
    fn compress(raw: &[u8], version: u16) -> Vec<u8> {
        let mut out = FORMAT_ID.to_le_bytes().to_vec();
        out.extend(version.to_le_bytes());
        let mut z = ZlibEncoder::new(Vec::new(), Compression::default());
        z.write_all(raw).unwrap();
        out.extend(z.finish().unwrap());
        out
    }

    /// What a shape's zlib stream holds.
    fn payload(s: &Shape, version: u16) -> Vec<u8> {
        let mut raw = Vec::new();
        let set = |on: bool, flag: u32| if on { flag } else { 0 };
        let flags = set(s.normals.is_some(), flags::NORMALS)
            | set(s.uvs.is_some(), flags::TEXCOORDS)
            | set(s.colors, flags::COLORS)
            | if s.double {
                flags::DOUBLE
            } else {
                flags::SINGLE
            };
        raw.extend(flags.to_le_bytes());
        if version == 4 {
            raw.extend(s.name.as_bytes());
            raw.push(0);
        }
        raw.extend((s.positions.len() as u64).to_le_bytes());
        raw.extend((s.tris.len() as u64).to_le_bytes());
        let mut put = |xs: &[f64]| {
            for &x in xs {
                if s.double {
                    raw.extend(x.to_le_bytes());
                } else {
                    raw.extend((x as f32).to_le_bytes());
                }
            }
        };
        put(s.positions.as_flattened());
        if let Some(n) = s.normals {
            put(n.as_flattened());
        }
        if let Some(t) = s.uvs {
            put(t.as_flattened());
        }
        if s.colors {
            put(&vec![0.5; 3 * s.positions.len()]);
        }
        for t in s.tris {
            for i in t {
                raw.extend(i.to_le_bytes());
            }
        }
        raw
    }

    /// A file of `shapes` with its end-of-file dictionary.
    pub(crate) fn encode(shapes: &[Shape], version: u16) -> Vec<u8> {
        let mut out = Vec::new();
        let mut offsets = Vec::new();
        for s in shapes {
            offsets.push(out.len() as u64);
            out.extend(encode_shape(s, version));
        }
        for o in &offsets {
            if version == 4 {
                out.extend(o.to_le_bytes());
            } else {
                out.extend((*o as u32).to_le_bytes());
            }
        }
        out.extend((shapes.len() as u32).to_le_bytes());
        out
    }

    const P: [[f64; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.1],
        [0.0, 1.0, 0.2],
    ];
    const N: [[f64; 3]; 4] = [[0.0, 0.0, 1.0]; 4];
    const T: [[f64; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    const I: [[u32; 3]; 2] = [[0, 1, 2], [0, 2, 3]];

    fn quad(double: bool) -> Shape<'static> {
        Shape {
            name: "quad",
            positions: &P,
            normals: Some(&N),
            uvs: Some(&T),
            colors: false,
            tris: &I,
            double,
        }
    }

    fn triangle() -> Shape<'static> {
        Shape {
            name: "tri",
            positions: &P[..3],
            normals: None,
            uvs: None,
            colors: true,
            tris: &I[..1],
            double: false,
        }
    }

    fn vec3s(p: &[[f64; 3]]) -> Vec<Vec3> {
        p.iter()
            .map(|v| Vec3::from_array(v.map(|x| x as f32)))
            .collect()
    }

    #[test]
    fn serialized_reads_both_precisions_and_versions() {
        for version in [3, 4] {
            for double in [false, true] {
                let bytes = encode(&[quad(double)], version);
                let m = parse_serialized(&bytes, "q.serialized", 0).unwrap();
                assert_eq!(m.name, if version == 4 { "quad" } else { "" });
                assert_eq!(m.positions, vec3s(&P));
                assert_eq!(m.normals, Some(vec3s(&N)));
                assert_eq!(
                    m.uvs,
                    Some(
                        T.iter()
                            .map(|t| Vec2::new(t[0] as f32, t[1] as f32))
                            .collect()
                    )
                );
                assert_eq!(m.triangles, I.to_vec());
                assert_eq!(m.flags & flags::DOUBLE != 0, double);
            }
        }
    }

    #[test]
    fn serialized_shape_index_picks_a_shape_past_colours() {
        for version in [3, 4] {
            let bytes = encode(&[quad(true), triangle(), quad(false)], version);
            let m = parse_serialized(&bytes, "m.serialized", 1).unwrap();
            assert_eq!(m.positions, vec3s(&P[..3]));
            assert_eq!((m.normals, m.uvs), (None, None));
            assert_eq!(m.triangles, vec![[0, 1, 2]]);
            let last = parse_serialized(&bytes, "m.serialized", 2).unwrap();
            assert_eq!(last.triangles, I.to_vec());
            let e = parse_serialized(&bytes, "m.serialized", 3).unwrap_err();
            assert!(
                format!("{e:#}").contains(
                    "m.serialized: shape_index 3 is out of range (the file has 3 shapes)"
                ),
                "{e:#}"
            );
        }
    }

    fn refused(bytes: &[u8], index: u32, needle: &str) {
        let e = format!(
            "{:#}",
            parse_serialized(bytes, "bad.serialized", index).unwrap_err()
        );
        assert!(e.starts_with("bad.serialized: "), "{e}");
        assert!(e.contains(needle), "expected '{needle}' in: {e}");
    }

    #[test]
    fn serialized_malformed_files_are_named_errors() {
        let good = encode(&[quad(false), triangle()], 4);
        assert!(parse_serialized(&good, "bad.serialized", 1).is_ok());
        refused(&good[..3], 0, "too short");
        let mut magic = good.clone();
        magic[0] = 0x1D;
        refused(&magic, 0, "format id 0x041D");
        let mut version = good.clone();
        version[2] = 5;
        refused(&version, 0, "format version 5");
        // Truncated inside the zlib stream: every cut of the first shape's stream is an error,
        // never a panic.
        let first = encode(&[quad(false)], 4);
        // (The last bytes of a stream may hold only its end code and checksum, which the
        // reader, as Mitsuba's, need not reach.)
        for cut in 4..first.len() - 24 {
            let e = format!(
                "{:#}",
                parse_serialized(&first[..cut], "bad.serialized", 0).unwrap_err()
            );
            assert!(e.contains("truncated") || e.contains("corrupt"), "{e}");
        }
        refused(&first[..first.len() - 20], 0, "truncated");
        // A corrupted stream byte.
        let mut corrupt = first.clone();
        corrupt[6] ^= 0xFF;
        assert!(parse_serialized(&corrupt, "bad.serialized", 0).is_err());
        // A dictionary claiming more shapes than the file holds.
        let mut dict = good.clone();
        let n = dict.len();
        dict[n - 4..].copy_from_slice(&u32::MAX.to_le_bytes());
        refused(&dict, 1, "claims 4294967295 shapes");
        // An offset past the data.
        let mut offset = good.clone();
        offset[n - 12..n - 4].copy_from_slice(&(n as u64).to_le_bytes());
        refused(&offset, 1, "past the shapes' data");
        // NaN vertices and indices out of range.
        let nan = [[0.0, f64::NAN, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let mut s = triangle();
        s.positions = &nan;
        refused(&encode(&[s], 4), 0, "vertex 0 is");
        let big = [1e39, 0.0, 0.0];
        let overflow = [[0.0; 3], big, [0.0, 1.0, 0.0]];
        let mut s = triangle();
        s.positions = &overflow;
        s.double = true;
        refused(&encode(&[s], 4), 0, "vertex 1 is");
        let mut s = triangle();
        let out_of_range = [[0, 1, 3]];
        s.tris = &out_of_range;
        refused(
            &encode(&[s], 4),
            0,
            "triangle 0 has vertex index 3, out of range (3 vertices)",
        );
    }

    /// A version 4 file of one shape whose stream holds `raw`.
    fn raw_file(raw: &[u8]) -> Vec<u8> {
        let mut z = ZlibEncoder::new(Vec::new(), Compression::default());
        z.write_all(raw).unwrap();
        let mut file = FORMAT_ID.to_le_bytes().to_vec();
        file.extend(4u16.to_le_bytes());
        file.extend(z.finish().unwrap());
        file
    }

    /// The start of a version 4 stream: single precision, no name, the two counts.
    fn counts(vertices: u64, triangles: u64) -> Vec<u8> {
        let mut raw = flags::SINGLE.to_le_bytes().to_vec();
        raw.push(0);
        raw.extend(vertices.to_le_bytes());
        raw.extend(triangles.to_le_bytes());
        raw
    }

    #[test]
    fn serialized_lying_counts_cost_an_error_not_memory() {
        // Counts far beyond what a few bytes of zlib can expand to are refused before reading.
        refused(&raw_file(&counts(1 << 31, 1 << 40)), 0, "more than its");
        // Counts within the expansion bound but beyond the stream: read as far as it goes.
        let mut raw = counts(3, 1000);
        raw.extend([0u8; 36]);
        let mut file = raw_file(&raw);
        file.extend([0u8; 200]);
        refused(&file, 0, "ends after 36 of the 12036 bytes");
        refused(&raw_file(&counts(1 << 33, 0)), 0, "32-bit indices");
        // Both precisions claimed.
        let mut raw = counts(0, 0);
        raw[..4].copy_from_slice(&(flags::SINGLE | flags::DOUBLE).to_le_bytes());
        refused(&raw_file(&raw), 0, "both single and double");
    }

    #[test]
    fn serialized_random_edits_are_errors_or_valid_meshes() {
        // Edits of the stream's contents (recompressed, so that they reach the parser) and of
        // the file's bytes: each read is an error or a mesh that holds together, never a panic.
        let mut state = 0x9e3779b97f4a7c15u64;
        let mut next = move |n: usize| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 33) as usize) % n
        };
        let (mut errors, mut meshes) = (0, 0);
        for case in 0..3000 {
            let version = [3, 4][case % 2];
            let mut raw = payload(&quad(case % 4 < 2), version);
            match next(3) {
                0 => {
                    let i = next(raw.len());
                    raw[i] = next(256) as u8;
                }
                1 => raw.truncate(next(raw.len())),
                _ => {
                    // A count or the flags set to a boundary value.
                    let at = [0, 4, 9, 13, 17][next(5)].min(raw.len() - 4);
                    let v = [0u32, 1, 3, 0xFFFF, u32::MAX][next(5)];
                    raw[at..at + 4].copy_from_slice(&v.to_le_bytes());
                }
            }
            let mut file = compress(&raw, version);
            let second = file.len() as u64;
            file.extend(encode(&[triangle()], version));
            // A dictionary for both shapes (the second's own dictionary becomes data).
            let entry = |o: u64| {
                if version == 4 {
                    o.to_le_bytes().to_vec()
                } else {
                    (o as u32).to_le_bytes().to_vec()
                }
            };
            file.extend(entry(0));
            file.extend(entry(second));
            file.extend(2u32.to_le_bytes());
            if next(4) == 0 {
                let i = next(file.len());
                file[i] = next(256) as u8;
            }
            match parse_serialized(&file, "f.serialized", next(3) as u32) {
                Err(e) => {
                    assert!(format!("{e:#}").starts_with("f.serialized: "), "{e:#}");
                    errors += 1;
                }
                Ok(m) => {
                    let n = m.positions.len();
                    assert!(m.positions.iter().all(|p| p.is_finite()));
                    assert!(m.triangles.iter().flatten().all(|&i| (i as usize) < n));
                    assert!(m.normals.as_ref().is_none_or(|v| v.len() == n));
                    assert!(m.uvs.as_ref().is_none_or(|v| v.len() == n));
                    meshes += 1;
                }
            }
        }
        // Both outcomes are exercised.
        assert!(
            errors > 300 && meshes > 300,
            "{errors} errors, {meshes} meshes"
        );
    }
}
