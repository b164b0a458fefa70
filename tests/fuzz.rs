//! Short, bounded fuzz tests of the scene loader and the materials (property tests with
//! `proptest`).
//!
//! Every property runs a fixed number of cases from a fixed seed (ChaCha, seeded from the
//! property's own constant), so a run is the same on every machine; nothing is written into the
//! repository (`failure_persistence: None`; scenes go to a temporary directory). A failure prints
//! the shrunk input. Each property prints how many cases it ran (see them with
//! `cargo test --release --test fuzz -- --nocapture`).
//!
//! 1. The scene loader: mutations of small shipped scenes (byte flips, truncation, line edits,
//!    numbers replaced by `nan`/`inf`/huge/tiny values, garbage tokens, unknown keys, bad face
//!    indices, missing files). `load_scene` must not panic; it either returns a scene whose
//!    invariants hold or an error that names the offending file. Single edits that make a scene
//!    certainly invalid must be refused.
//! 3. The Mitsuba XML and PLY readers (section at the end): mutations of the hand-written
//!    Mitsuba scene and its PLY mesh (ASCII and binary): the same promise, the error naming
//!    the XML or the PLY file; a face index out of range and a `ref` to nothing are refused.
//! 2. The materials: `sample`, `eval`, `pdf` and `albedo` on arbitrary normals, exactly and
//!    nearly grazing directions, directions below the surface and the ends of `[0, 1)`.

use std::f32::consts::FRAC_1_PI;
use std::fmt::Debug;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use glam::{DVec3, Vec2, Vec3};
use proptest::prelude::*;
use proptest::sample::{select, Index};
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestError, TestRng, TestRunner};
use wisp::material::{BsdfSample, Dielectric, Lambert, Material, Mirror, Phong};
use wisp::scene::{load_scene, load_scene_with, Scene};

// ---------------------------------------------------------------------------------------------
// Running a property.
// ---------------------------------------------------------------------------------------------

/// Runs `test` on `cases` inputs drawn from `strategy` with a fixed seed and prints how many
/// ran; panics with the shrunk input on failure.
fn run_property<S>(
    name: &str,
    cases: u32,
    seed: u64,
    strategy: S,
    test: impl Fn(S::Value) -> Result<(), String>,
) where
    S: Strategy,
    S::Value: Debug,
{
    let config = Config {
        cases,
        // No `proptest-regressions` files in the repository.
        failure_persistence: None,
        max_shrink_iters: 4096,
        ..Config::default()
    };
    let mut seed_bytes = [0u8; 32];
    seed_bytes[..8].copy_from_slice(&seed.to_le_bytes());
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &seed_bytes);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let ran = AtomicUsize::new(0);
    let result = runner.run(&strategy, |value| {
        ran.fetch_add(1, Ordering::Relaxed);
        test(value).map_err(TestCaseError::fail)
    });
    let ran = ran.into_inner();
    match result {
        Ok(()) => println!("{name}: {ran} cases passed"),
        Err(TestError::Fail(reason, input)) => {
            panic!("{name}: {reason}\nshrunk input: {input:#?}\n({ran} cases run)")
        }
        Err(TestError::Abort(reason)) => panic!("{name}: aborted: {reason}"),
    }
}

// ---------------------------------------------------------------------------------------------
// 1. The scene loader.
// ---------------------------------------------------------------------------------------------

/// The three files of a scene.
#[derive(Clone, Debug)]
struct SceneFiles {
    /// `[scene.toml, OBJ, MTL]` names, in this order.
    names: [String; 3],
    texts: [String; 3],
}

const TOML: usize = 0;
const OBJ: usize = 1;
const MTL: usize = 2;

/// Small shipped scenes to mutate, and what each exercises: `cornell-empty` gets the MTL of
/// `cornell-caustic` (same wall materials, plus a glass and a mirror, so the Dirac branches of the
/// material conversion are parsed), `cornell-glossy` has a Phong material, `cornell-closed-point` a
/// `[[point_light]]`, `furnace` an emitter that also reflects.
fn bases() -> Vec<SceneFiles> {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let read = |dir: &str, file: &str| {
        std::fs::read_to_string(scenes.join(dir).join(file))
            .unwrap_or_else(|e| panic!("{dir}/{file}: {e}"))
    };
    [
        ("cornell-empty", "cornell-caustic"),
        ("cornell-glossy", "cornell-glossy"),
        ("cornell-closed-point", "cornell-closed-point"),
        ("furnace", "furnace"),
    ]
    .iter()
    .map(|&(name, mtl_from)| SceneFiles {
        names: [
            "scene.toml".to_string(),
            format!("{name}.obj"),
            format!("{name}.mtl"),
        ],
        texts: [
            read(name, "scene.toml"),
            read(name, &format!("{name}.obj")),
            read(mtl_from, &format!("{mtl_from}.mtl")),
        ],
    })
    .collect()
}

/// One mutation of one file. Textual edits see the file as UTF-8 (lossily, after a byte edit).
#[derive(Clone, Debug)]
enum Edit {
    FlipBits {
        at: Index,
        mask: u8,
    },
    InsertByte {
        at: Index,
        byte: u8,
    },
    DeleteByte {
        at: Index,
    },
    Truncate {
        at: Index,
    },
    DuplicateLine {
        line: Index,
    },
    DeleteLine {
        line: Index,
    },
    SwapLines {
        a: Index,
        b: Index,
    },
    /// Replaces the `which`-th number of the file.
    ReplaceNumber {
        which: Index,
        token: String,
    },
    /// Replaces the `which`-th word (keys, names, file names, numbers).
    ReplaceWord {
        which: Index,
        token: String,
    },
    /// Appends a token to a line.
    AppendToken {
        line: Index,
        token: String,
    },
    /// Inserts a line (or block); `invalid` when the line alone makes any scene invalid.
    InsertLine {
        at: Index,
        text: String,
        invalid: bool,
    },
    /// Multiplies the numbers of the vertex (OBJ) or camera and light (TOML) lines by `10^exp`.
    Scale {
        exp: i32,
    },
}

/// A mutated scene: the base, the file edited, the edits, and maybe a file deleted.
#[derive(Clone, Debug)]
struct SceneCase {
    base: usize,
    file: usize,
    edits: Vec<Edit>,
    delete: Option<usize>,
}

/// Numbers that break parsers: non-finite, beyond f32, subnormal, zero, negative, integers
/// beyond u32 and i64.
const NUMBERS: &[&str] = &[
    "nan",
    "NaN",
    "-nan",
    "inf",
    "-inf",
    "+inf",
    "infinity",
    "-1",
    "1e39",
    "-1e39",
    "1e-45",
    "-1e-45",
    "1e-40",
    "0",
    "-0",
    "0.0",
    "1",
    "2",
    "0.5",
    "1.0000001",
    "3.4028235e38",
    "1e308",
    "1e-320",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "-9223372036854775808",
    "99999999999999999999999",
    "1e20",
    "-1e20",
    "1e-20",
    "0x10",
];

/// Tokens for face corners: zero, negative, out of range, with texture and normal indices.
const FACE_TOKENS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "-4",
    "-25",
    "-9223372036854775807",
    "1",
    "3",
    "25",
    "1000000",
    "4294967297",
    "9223372036854775807",
    "1/1",
    "1/-3",
    "1//1",
    "2/0",
    "1/2/3/4",
    "1/-9223372036854775807",
    "x",
    "/",
    "//",
];

/// Words that mean something to one of the parsers, names that do and do not exist, and
/// characters that break tokenisers. `{OBJ}` and `{MTL}` stand for the scene's own files.
const WORDS: &[&str] = &[
    "",
    ".",
    "..",
    "/",
    "missing.obj",
    "missing.mtl",
    "scene.toml",
    "{OBJ}",
    "{MTL}",
    "white",
    "glass",
    "mirror",
    "glossy",
    "light",
    "furnace",
    "nope",
    "v",
    "f",
    "vt",
    "vn",
    "o",
    "g",
    "l",
    "p",
    "usemtl",
    "mtllib",
    "newmtl",
    "Kd",
    "Ks",
    "Ke",
    "Ns",
    "Ni",
    "illum",
    "d",
    "Tf",
    "Ka",
    "Pr",
    "map_Kd",
    "mesh",
    "camera",
    "position",
    "look_at",
    "intensity",
    "fov",
    "width",
    "zoom",
    "#",
    "\"",
    "[",
    "]",
    "=",
    "\\",
    "\u{feff}",
    "\u{e9}",
    "\0",
];

fn number_token() -> BoxedStrategy<String> {
    prop_oneof![
        4 => select(NUMBERS).prop_map(str::to_string),
        1 => any::<f32>().prop_map(|x| format!("{x:?}")),
        1 => any::<f32>().prop_map(|x| format!("{x:e}")),
        1 => any::<i64>().prop_map(|x| x.to_string()),
        1 => (0u32..300).prop_map(|x| x.to_string()),
    ]
    .boxed()
}

/// A valid number, often extreme, sometimes any number token.
fn magnitude() -> BoxedStrategy<String> {
    prop_oneof![
        3 => select(&["1", "-1", "278.0", "1e-30", "1e20", "-1e20", "3e38", "3.4028235e38"][..])
            .prop_map(str::to_string),
        1 => number_token(),
    ]
    .boxed()
}

fn word_token() -> BoxedStrategy<String> {
    prop_oneof![
        4 => select(WORDS).prop_map(str::to_string),
        2 => number_token(),
        1 => select(FACE_TOKENS).prop_map(str::to_string),
        1 => "[ -~]{0,6}",
    ]
    .boxed()
}

/// Whether `token` is, to Rust's f32 parser, not a finite number (the loader's own checks).
fn not_finite_f32(token: &str) -> bool {
    !token.parse::<f32>().is_ok_and(f32::is_finite)
}

/// Whether `token` is a number outside what a finite f32 can hold (non-finite, or overflowing
/// the cast from TOML's f64); such a value on a camera or light line must be refused.
fn non_finite_number(token: &str) -> bool {
    token.parse::<f64>().is_ok_and(|x| !(x as f32).is_finite())
}

/// Lines (or blocks) to insert into each kind of file, with whether they alone make any scene
/// invalid.
fn inserted_line(file: usize) -> BoxedStrategy<(String, bool)> {
    let n = number_token;
    match file {
        TOML => prop_oneof![
            // Keys no table of scene.toml knows (every table denies unknown fields).
            2 => select(&["zoom = 2", "colour = [1.0, 1.0, 1.0]", "radius = 5.0",
                          "foo = \"bar\""][..])
                .prop_map(|s| (s.to_string(), true)),
            2 => (select(&["fov", "width", "height", "mesh", "position", "look_at", "up",
                           "intensity", "passes", "time"][..]), n())
                .prop_map(|(k, v)| (format!("{k} = {v}"), false)),
            1 => select(&["[camera]", "[render]", "[extra]", "[[point_light]]", "[[procedural]]",
                          "mesh = \"\"", "mesh = \".\"", "mesh = \"missing.obj\""][..])
                .prop_map(|s| (s.to_string(), false)),
            2 => (n(), n(), n(), n(), n(), n()).prop_map(|(a, b, c, d, e, f)| (
                format!("[[point_light]]\nposition = [{a}, {b}, {c}]\nintensity = [{d}, {e}, {f}]"),
                false,
            )),
            1 => (n(), n(), n(), select(&["vpl", "pt", "bogus", ""][..])).prop_map(|(p, l, t, m)| (
                format!("[render]\npasses = {p}\nlight_paths = {l}\ntime = {t}\nmethod = \"{m}\""),
                false,
            )),
            // Subdivisions stay small (or invalid): 10 would build 21 million triangles. Sizes
            // are mostly valid, so that the block is often accepted, and often extreme.
            3 => (select(&["white", "furnace", "glossy", "glass", "nope", ""][..]),
                  (magnitude(), magnitude(), magnitude()), magnitude(),
                  select(&["0", "1", "2", "-1", "11", "1e3", "nan", "4294967296"][..]),
                  prop_oneof![
                      3 => select(&["0", "0.5", "-0.5", "0.99"][..]).prop_map(str::to_string),
                      1 => n(),
                  ])
                .prop_map(|(m, (x, y, z), r, s, d)| (
                    format!("[[procedural]]\nshape = \"displaced-sphere\"\nmaterial = \"{m}\"\n\
                             center = [{x}, {y}, {z}]\nradius = {r}\nsubdivisions = {s}\n\
                             displacement = {d}"),
                    false,
                )),
        ]
        .boxed(),
        OBJ => prop_oneof![
            2 => (n(), n(), n()).prop_map(|(a, b, c)| {
                let invalid = [&a, &b, &c].iter().any(|t| not_finite_f32(t));
                (format!("v {a} {b} {c}"), invalid)
            }),
            2 => prop::collection::vec(select(FACE_TOKENS), 3..6)
                .prop_map(|c| (format!("f {}", c.join(" ")), false)),
            1 => select(&["f 0 1 2", "f 1 2", "f 1 2 x", "f"][..])
                .prop_map(|s| (s.to_string(), true)),
            1 => (n(), n()).prop_map(|(a, b)| (format!("vt {a} {b}"), false)),
            1 => (n(), n(), n()).prop_map(|(a, b, c)| (format!("vn {a} {b} {c}"), false)),
            2 => select(&["o extra", "g extra", "usemtl glass", "usemtl mirror", "usemtl glossy",
                          "usemtl nope", "usemtl", "mtllib missing.mtl", "mtllib {OBJ}",
                          "mtllib scene.toml", "mtllib", "mtllib .", "s off", "l 1 2", "p 1",
                          "# comment", "xyz 1 2 3", "vp 1 2", "f 1/1/1 2/2/2 3/3/3",
                          "f 1//1 2//1 3//1"][..])
                .prop_map(|s| (s.to_string(), false)),
        ]
        .boxed(),
        _ => prop_oneof![
            3 => (select(&["Kd", "Ks", "Ke", "Ns", "Ni", "d", "illum", "Ka", "Tf"][..]),
                  prop::collection::vec(n(), 1..5))
                .prop_map(|(k, v)| {
                    let want = if matches!(k, "Ns" | "Ni" | "d" | "illum") { 1 } else { 3 };
                    // The loader checks every MTL line for count and finiteness.
                    let invalid = v.len() != want || v.iter().any(|t| not_finite_f32(t));
                    (format!("{k} {}", v.join(" ")), invalid)
                }),
            1 => select(&["Pr 0.5", "map_Kd tex.png", "Tr 0.5", "bump b.png"][..])
                .prop_map(|s| (s.to_string(), true)),
            1 => (0u32..13).prop_map(|i| (format!("illum {i}"), false)),
            1 => select(&["newmtl", "newmtl extra", "newmtl white", "# comment", ""][..])
                .prop_map(|s| (s.to_string(), false)),
        ]
        .boxed(),
    }
}

fn edit(file: usize) -> BoxedStrategy<Edit> {
    prop_oneof![
        2 => (any::<Index>(), 1u8..=255).prop_map(|(at, mask)| Edit::FlipBits { at, mask }),
        1 => (any::<Index>(), any::<u8>()).prop_map(|(at, byte)| Edit::InsertByte { at, byte }),
        1 => any::<Index>().prop_map(|at| Edit::DeleteByte { at }),
        1 => any::<Index>().prop_map(|at| Edit::Truncate { at }),
        1 => any::<Index>().prop_map(|line| Edit::DuplicateLine { line }),
        1 => any::<Index>().prop_map(|line| Edit::DeleteLine { line }),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::SwapLines { a, b }),
        4 => (any::<Index>(), prop_oneof![3 => number_token(),
                                           1 => select(FACE_TOKENS).prop_map(str::to_string)])
            .prop_map(|(which, token)| Edit::ReplaceNumber { which, token }),
        3 => (any::<Index>(), word_token())
            .prop_map(|(which, token)| Edit::ReplaceWord { which, token }),
        1 => (any::<Index>(), word_token())
            .prop_map(|(line, token)| Edit::AppendToken { line, token }),
        3 => (any::<Index>(), inserted_line(file))
            .prop_map(|(at, (text, invalid))| Edit::InsertLine { at, text, invalid }),
        1 => (-46i32..=40).prop_map(|exp| Edit::Scale { exp }),
    ]
    .boxed()
}

fn scene_case() -> impl Strategy<Value = SceneCase> {
    (0..4usize, 0..3usize).prop_flat_map(|(base, file)| {
        (
            Just(base),
            Just(file),
            prop::collection::vec(edit(file), 1..4),
            prop_oneof![9 => Just(None), 1 => (0..3usize).prop_map(Some)],
        )
            .prop_map(|(base, file, edits, delete)| SceneCase {
                base,
                file,
                edits,
                delete,
            })
    })
}

/// A number of the text: its line and byte range.
struct Span {
    line: usize,
    start: usize,
    end: usize,
}

/// Maximal runs of characters for which `inside` holds, by line.
fn runs(lines: &[String], inside: impl Fn(char) -> bool) -> Vec<Span> {
    let mut out = Vec::new();
    for (line, text) in lines.iter().enumerate() {
        let mut start = None;
        for (i, c) in text.char_indices().chain([(text.len(), ' ')]) {
            match (start, inside(c) && i < text.len()) {
                (None, true) => start = Some(i),
                (Some(s), false) => {
                    out.push(Span {
                        line,
                        start: s,
                        end: i,
                    });
                    start = None;
                }
                _ => {}
            }
        }
    }
    out
}

/// Maximal runs of word characters (`[0-9A-Za-z.+-]`) that parse as a number, by line.
fn numbers(lines: &[String]) -> Vec<Span> {
    runs(lines, |c| {
        c.is_ascii_alphanumeric() || matches!(c, '.' | '+' | '-')
    })
    .into_iter()
    .filter(|s| lines[s.line][s.start..s.end].parse::<f64>().is_ok())
    .collect()
}

/// Words: runs of characters other than white space and `[],="`, by line.
fn words(lines: &[String]) -> Vec<Span> {
    runs(lines, |c| {
        !(c.is_whitespace() || matches!(c, '[' | ']' | ',' | '=' | '"'))
    })
}

fn first_word(line: &str) -> &str {
    line.split_whitespace().next().unwrap_or("")
}

/// Whether replacing the number `span` by `token` certainly makes the scene invalid, by what the
/// loader's documentation and its format promise (`file` says which parser reads the text).
fn replacement_is_invalid(file: usize, lines: &[String], span: &Span, token: &str) -> bool {
    let line = &lines[span.line];
    let single = !token.is_empty() && !token.contains(char::is_whitespace);
    if !single || line.trim_start().starts_with('#') {
        return false;
    }
    // Which word of the line the number is (words are whitespace-separated here).
    let word_index = line[..span.start].split_whitespace().count();
    match (file, first_word(line)) {
        // A vertex coordinate that is not a finite f32.
        (OBJ, "v") => (1..=3).contains(&word_index) && not_finite_f32(token),
        // A face corner that is zero, beyond every vertex of the file, before the first vertex,
        // or not an integer.
        (OBJ, "f") if !token.contains('/') && !line[span.start..span.end].contains('/') => {
            let total = lines.iter().filter(|l| first_word(l) == "v").count() as i64;
            let before = lines[..span.line]
                .iter()
                .filter(|l| first_word(l) == "v")
                .count() as i64;
            match token.parse::<i64>() {
                Ok(k) => k == 0 || k > total || k < -before,
                Err(_) => true,
            }
        }
        (MTL, key @ ("Kd" | "Ks" | "Ke" | "Ns" | "Ni" | "d" | "illum" | "Ka" | "Tf")) => {
            let x = token.parse::<f32>().ok();
            not_finite_f32(token)
                || (matches!(key, "Kd" | "Ks") && x.is_some_and(|x| !(0.0..=1.0).contains(&x)))
                || (key == "Ke" && x.is_some_and(|x| x < 0.0))
        }
        // Every number of the shipped scene.toml files is a camera or light quantity, checked
        // for finiteness; width and height must be positive integers.
        (TOML, key) => {
            let width_or_height = matches!(key, "width" | "height");
            non_finite_number(token)
                || (width_or_height
                    && token
                        .parse::<f64>()
                        .is_ok_and(|x| x < 1.0 || x.fract() != 0.0))
        }
        _ => false,
    }
}

/// Applies `edit` to `bytes`; returns whether the edit alone makes the scene invalid.
fn apply(edit: &Edit, file: usize, names: &[String; 3], bytes: &mut Vec<u8>) -> bool {
    let substitute = |t: &str| {
        t.replace("{OBJ}", &names[OBJ])
            .replace("{MTL}", &names[MTL])
    };
    let text = String::from_utf8_lossy(bytes).into_owned();
    let mut lines: Vec<String> = text.split('\n').map(str::to_string).collect();
    let mut invalid = false;
    match edit {
        Edit::FlipBits { at, mask } => {
            if !bytes.is_empty() {
                let i = at.index(bytes.len());
                bytes[i] ^= mask;
            }
            return false;
        }
        Edit::InsertByte { at, byte } => {
            let i = at.index(bytes.len() + 1);
            bytes.insert(i, *byte);
            return false;
        }
        Edit::DeleteByte { at } => {
            if !bytes.is_empty() {
                bytes.remove(at.index(bytes.len()));
            }
            return false;
        }
        Edit::Truncate { at } => {
            let i = at.index(bytes.len() + 1);
            bytes.truncate(i);
            return false;
        }
        Edit::DuplicateLine { line } => {
            let i = line.index(lines.len());
            lines.insert(i, lines[i].clone());
        }
        Edit::DeleteLine { line } => {
            lines.remove(line.index(lines.len()));
        }
        Edit::SwapLines { a, b } => {
            let (a, b) = (a.index(lines.len()), b.index(lines.len()));
            lines.swap(a, b);
        }
        Edit::ReplaceNumber { which, token } => {
            let spans = numbers(&lines);
            if !spans.is_empty() {
                let s = &spans[which.index(spans.len())];
                invalid = replacement_is_invalid(file, &lines, s, token);
                lines[s.line].replace_range(s.start..s.end, token);
            }
        }
        Edit::ReplaceWord { which, token } => {
            let spans = words(&lines);
            if !spans.is_empty() {
                let s = &spans[which.index(spans.len())];
                lines[s.line].replace_range(s.start..s.end, &substitute(token));
            }
        }
        Edit::AppendToken { line, token } => {
            let i = line.index(lines.len());
            lines[i] = format!("{} {}", lines[i], substitute(token));
        }
        Edit::InsertLine {
            at,
            text,
            invalid: inv,
        } => {
            let i = at.index(lines.len() + 1);
            lines.insert(i, substitute(text));
            invalid = *inv;
        }
        Edit::Scale { exp } => {
            let keys: &[&str] = match file {
                OBJ => &["v"],
                TOML => &["position", "look_at", "up", "intensity"],
                _ => &[],
            };
            let factor = 10f64.powi(*exp);
            let spans = numbers(&lines);
            // Right to left, so earlier spans stay valid.
            for s in spans.iter().rev() {
                let line = &lines[s.line];
                if keys.contains(&first_word(line)) {
                    let x: f64 = line[s.start..s.end].parse().unwrap();
                    let scaled = format!("{:e}", x * factor);
                    lines[s.line].replace_range(s.start..s.end, &scaled);
                }
            }
        }
    }
    *bytes = lines.join("\n").into_bytes();
    invalid
}

/// What `load_scene` promises about a scene it accepts (loader.rs, scene/mod.rs, camera.rs).
fn check_scene(s: &Scene) -> Result<(), String> {
    let t = s.triangle_count();
    if t == 0 {
        return Err("no triangles".into());
    }
    if [
        s.normals.len(),
        s.areas.len(),
        s.tri_material.len(),
        s.tri_object.len(),
    ] != [t; 4]
    {
        return Err("per-triangle arrays differ in length".into());
    }
    if let Some(p) = s.positions.iter().find(|p| !p.is_finite()) {
        return Err(format!("non-finite position {p}"));
    }
    if !(s.bounds_min.is_finite() && s.bounds_max.is_finite()) {
        return Err(format!(
            "non-finite bounds {} {}",
            s.bounds_min, s.bounds_max
        ));
    }
    for (k, &[a, b, c]) in s.indices.iter().enumerate() {
        let n = s.positions.len() as u32;
        if a >= n || b >= n || c >= n {
            return Err(format!("triangle {k} indexes beyond {n} positions"));
        }
        for p in s.triangle(k as u32) {
            if p.cmplt(s.bounds_min).any() || p.cmpgt(s.bounds_max).any() {
                return Err(format!("triangle {k} vertex {p} outside the bounds"));
            }
        }
        let normal = s.normals[k];
        if !normal.is_finite() || (normal.length() - 1.0).abs() > 1e-4 {
            return Err(format!("triangle {k} normal {normal} is not unit"));
        }
        let area = s.areas[k];
        if !(area.is_finite() && area > 0.0) {
            return Err(format!("triangle {k} area {area}"));
        }
        if s.tri_material[k] as usize >= s.materials.len()
            || s.tri_object[k] as usize >= s.objects.len()
        {
            return Err(format!("triangle {k} material or object out of range"));
        }
    }
    let in_unit = |c: Vec3| c.is_finite() && c.min_element() >= 0.0 && c.max_element() <= 1.0;
    for m in &s.materials {
        let ok = match &m.bsdf {
            Material::Lambert(l) => in_unit(l.kd),
            Material::Phong(p) => {
                in_unit(p.kd)
                    && in_unit(p.ks)
                    && (p.kd + p.ks).max_element() <= 1.0
                    && p.exponent.is_finite()
                    && p.exponent >= 0.0
            }
            Material::Mirror(r) => in_unit(r.ks),
            Material::Dielectric(d) => d.ior.is_finite() && d.ior > 0.0,
            // OBJ/MTL and TOML scenes make none of Mitsuba's lobes.
            other => return Err(format!("a Mitsuba lobe from an OBJ scene: {other:?}")),
        };
        if !ok {
            return Err(format!("material out of range: {m:?}"));
        }
        if !(m.emission.is_finite() && m.emission.min_element() >= 0.0) {
            return Err(format!("emission out of range: {m:?}"));
        }
    }
    let c = &s.camera;
    let unit = |v: Vec3| v.is_finite() && (v.length() - 1.0).abs() < 1e-4;
    if c.width == 0 || c.height == 0 || c.width as u64 * c.height as u64 > 1 << 26 {
        return Err(format!("camera resolution {} x {}", c.width, c.height));
    }
    let fov_ok = c.fov_degrees > 0.0 && c.fov_degrees < 180.0;
    if !fov_ok || !c.position.is_finite() {
        return Err(format!("camera {c:?}"));
    }
    let orthonormal = unit(c.forward)
        && unit(c.right)
        && unit(c.up)
        && c.forward.dot(c.right).abs() <= 1e-4
        && c.forward.dot(c.up).abs() <= 1e-4
        && c.right.dot(c.up).abs() <= 1e-4;
    if !orthonormal {
        return Err(format!("camera frame not orthonormal: {c:?}"));
    }
    for l in &s.point_lights {
        let (p, i) = (Vec3::from_array(l.position), Vec3::from_array(l.intensity));
        if !(p.is_finite() && i.is_finite() && i.min_element() >= 0.0) {
            return Err(format!("point light {l:?}"));
        }
        if p.cmplt(s.bounds_min).any() || p.cmpgt(s.bounds_max).any() {
            return Err(format!("point light {l:?} outside the bounds"));
        }
    }
    let d = &s.defaults;
    if d.passes == Some(0)
        || d.light_paths == Some(0)
        || d.time.is_some_and(|t| !(t.is_finite() && t > 0.0))
    {
        return Err(format!("render defaults {d:?}"));
    }
    Ok(())
}

/// Whether an error message names the file that is wrong: a file of the scene directory, given
/// by its path as the loader labels it (`<dir>/<name>`). The name must be the edited file, the
/// deleted one, a file that the edit newly references, or one that cannot be read as a file
/// (missing); a message that names only the directory (`mesh = ""`) names no file.
fn error_names_file(msg: &str, dir: &Path, case: &SceneCase, files: &SceneFiles) -> bool {
    let edited = &files.names[case.file];
    let prefix = format!("{}/", dir.display());
    let original = &files.texts[case.file];
    let mutated = std::fs::read(dir.join(edited))
        .map(|b| String::from_utf8_lossy(&b).into_owned())
        .unwrap_or_default();
    msg.match_indices(&prefix).any(|(i, _)| {
        let rest = &msg[i + prefix.len()..];
        let name = &rest[..rest.find(':').unwrap_or(rest.len())];
        if name.is_empty() || dir.join(name).is_dir() {
            return false;
        }
        name == edited
            || case.delete.is_some_and(|d| files.names[d] == name)
            || (mutated.contains(name) && !original.contains(name))
            || !dir.join(name).is_file()
    })
}

/// Outcomes of the scene cases, reported so that a fuzzer that only ever produces parse errors
/// would show.
#[derive(Default)]
struct Outcomes {
    accepted: AtomicUsize,
    refused: AtomicUsize,
    must_fail: AtomicUsize,
}

/// Writes the mutated scene into `dir`, loads it, and checks the outcome.
fn check_scene_case(
    case: &SceneCase,
    bases: &[SceneFiles],
    dir: &Path,
    outcomes: &Outcomes,
) -> Result<(), String> {
    let files = &bases[case.base];
    for f in 0..3 {
        let _ = std::fs::remove_file(dir.join(&files.names[f]));
    }
    let mut bytes = files.texts[case.file].clone().into_bytes();
    let mut invalid = false;
    for e in &case.edits {
        invalid = apply(e, case.file, &files.names, &mut bytes);
    }
    // Only a single edit is known to make the scene invalid: a later edit may undo an earlier.
    let must_fail = invalid && case.edits.len() == 1 && case.delete.is_none();
    if must_fail {
        outcomes.must_fail.fetch_add(1, Ordering::Relaxed);
    }
    for f in 0..3 {
        if Some(f) == case.delete {
            continue;
        }
        let content = if f == case.file {
            bytes.clone()
        } else {
            files.texts[f].clone().into_bytes()
        };
        std::fs::write(dir.join(&files.names[f]), content).map_err(|e| e.to_string())?;
    }
    let edited_text = || {
        String::from_utf8_lossy(
            &std::fs::read(dir.join(&files.names[case.file])).unwrap_or_default(),
        )
        .into_owned()
    };
    let result = catch_unwind(AssertUnwindSafe(|| load_scene(dir)));
    match result {
        Err(panic) => {
            let what = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(format!(
                "load_scene panicked: {what}\nedited {}:\n{}",
                files.names[case.file],
                edited_text()
            ))
        }
        Ok(Ok(scene)) => {
            outcomes.accepted.fetch_add(1, Ordering::Relaxed);
            if must_fail {
                return Err(format!(
                    "an invalid scene was accepted; edited {}:\n{}",
                    files.names[case.file],
                    edited_text()
                ));
            }
            check_scene(&scene).map_err(|e| {
                format!(
                    "accepted scene breaks an invariant: {e}\nedited {}:\n{}",
                    files.names[case.file],
                    edited_text()
                )
            })
        }
        Ok(Err(e)) => {
            outcomes.refused.fetch_add(1, Ordering::Relaxed);
            let msg = format!("{e:#}");
            if error_names_file(&msg, dir, case, files) {
                Ok(())
            } else {
                Err(format!(
                    "error names no file: {msg}\nedited {}:\n{}",
                    files.names[case.file],
                    edited_text()
                ))
            }
        }
    }
}

#[test]
fn fuzz_scene_loader() {
    const CASES: u32 = 20_000;
    let bases = bases();
    let dir = tempfile::tempdir().unwrap();
    // The unmutated scenes load: a failure below is the mutation's doing.
    for b in &bases {
        for (name, text) in b.names.iter().zip(&b.texts) {
            std::fs::write(dir.path().join(name), text).unwrap();
        }
        let scene = load_scene(dir.path()).unwrap_or_else(|e| panic!("{e:#}"));
        check_scene(&scene).unwrap();
        for name in &b.names {
            std::fs::remove_file(dir.path().join(name)).unwrap();
        }
    }
    let outcomes = Outcomes::default();
    run_property("scene loader", CASES, 0x5ce1e, scene_case(), |case| {
        check_scene_case(&case, &bases, dir.path(), &outcomes)
    });
    let accepted = outcomes.accepted.into_inner();
    let refused = outcomes.refused.into_inner();
    println!(
        "scene loader: {accepted} mutated scenes accepted, {refused} refused, {} of them by a \
         single edit known to be invalid",
        outcomes.must_fail.into_inner()
    );
    // Both outcomes must be exercised, or the property tests little.
    assert!(accepted > CASES as usize / 10 && refused > CASES as usize / 10);
}

// ---------------------------------------------------------------------------------------------
// 2. Materials.
// ---------------------------------------------------------------------------------------------

/// The one place that calls `Material::sample`, so a change of its signature is one edit here.
fn sample(m: &Material, n: Vec3, wo: Vec3, u: Vec2, u_lobe: f32) -> Option<BsdfSample> {
    m.sample(n, wo, u, u_lobe, &mut wisp::stats::Guards::default())
}

/// The largest f32 below 1.
const ONE_MINUS: f32 = 1.0 - f32::EPSILON / 2.0;
const EPS: f32 = f32::EPSILON;

/// A random number in `[0, 1)`, with its ends and tiny values over-represented.
fn unit_interval() -> BoxedStrategy<f32> {
    prop_oneof![
        4 => 0.0f32..1.0,
        1 => Just(0.0f32),
        1 => Just(ONE_MINUS),
        1 => select(&[1e-45f32, 1e-38, 1e-7, 0.5, 1.0 - 1e-6][..]),
    ]
    .boxed()
}

fn unit_from(v: DVec3) -> Vec3 {
    v.normalize().as_vec3().normalize()
}

/// A unit direction, uniform on the sphere.
fn any_direction() -> BoxedStrategy<Vec3> {
    (-1.0f64..=1.0, 0.0f64..std::f64::consts::TAU)
        .prop_map(|(z, phi)| {
            let r = (1.0 - z * z).max(0.0).sqrt();
            unit_from(DVec3::new(r * phi.cos(), r * phi.sin(), z))
        })
        .boxed()
}

/// An axis, signed.
fn axis() -> BoxedStrategy<Vec3> {
    select(
        &[
            Vec3::X,
            Vec3::NEG_X,
            Vec3::Y,
            Vec3::NEG_Y,
            Vec3::Z,
            Vec3::NEG_Z,
        ][..],
    )
    .boxed()
}

/// A normal and a direction with `n.dot(w) == 0` exactly in f32: an axis and a direction in its
/// plane, or a normal in a coordinate plane and the axis normal to that plane.
fn exactly_grazing() -> BoxedStrategy<(Vec3, Vec3)> {
    (
        0..3usize,
        0.0f64..std::f64::consts::TAU,
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(|(k, phi, flip, axis_normal)| {
            let mut e = [0.0f32; 3];
            e[k] = if flip { -1.0 } else { 1.0 };
            let axis = Vec3::from_array(e);
            let mut p = [0.0f64; 3];
            p[(k + 1) % 3] = phi.cos();
            p[(k + 2) % 3] = phi.sin();
            let in_plane = unit_from(DVec3::from_array(p));
            let (n, w) = if axis_normal {
                (axis, in_plane)
            } else {
                (in_plane, axis)
            };
            assert_eq!(n.dot(w), 0.0);
            (n, w)
        })
        .boxed()
}

/// A normal and a direction `eps` off its plane (`eps` of either sign).
fn nearly_grazing() -> BoxedStrategy<(Vec3, Vec3)> {
    (
        any_direction(),
        any_direction(),
        select(
            &[
                1e-7f64, -1e-7, 1e-6, -1e-6, 1e-4, -1e-4, 1e-2, -1e-2, 1e-30, -1e-30,
            ][..],
        ),
    )
        .prop_filter_map("parallel", |(n, a, eps)| {
            let t = n.as_dvec3().cross(a.as_dvec3());
            (t.length() > 1e-3).then(|| (n, unit_from(t.normalize() + n.as_dvec3() * eps)))
        })
        .boxed()
}

/// A normal (any direction) and a direction relative to it.
fn normal_and_direction() -> BoxedStrategy<(Vec3, Vec3)> {
    prop_oneof![
        3 => (any_direction(), any_direction()),
        1 => (axis(), any_direction()),
        2 => exactly_grazing(),
        2 => nearly_grazing(),
        // Along the normal, or opposite it.
        1 => (any_direction(), any::<bool>()).prop_map(|(n, flip)| (n, if flip { -n } else { n })),
    ]
    .boxed()
}

fn color() -> BoxedStrategy<Vec3> {
    let channel = prop_oneof![4 => 0.0f32..=1.0, 1 => Just(0.0f32), 1 => Just(1.0f32)];
    (channel.clone(), channel.clone(), channel)
        .prop_map(|(r, g, b)| Vec3::new(r, g, b))
        .boxed()
}

fn exponent() -> BoxedStrategy<f32> {
    prop_oneof![
        1 => select(&[0.0f32, 1.0, 50.0, 1e4, 1e6][..]),
        1 => (-3.0f64..=6.0).prop_map(|l| 10f64.powf(l) as f32),
    ]
    .boxed()
}

fn material() -> BoxedStrategy<Material> {
    prop_oneof![
        2 => color().prop_map(|kd| Material::Lambert(Lambert { kd })),
        // ks takes a share of what kd leaves in each channel: max(kd + ks) <= 1.
        4 => (color(), color(), exponent()).prop_map(|(kd, share, exponent)| {
            let ks = share * (Vec3::ONE - kd);
            Material::Phong(Phong { kd, ks, exponent })
        }),
        1 => color().prop_map(|ks| Material::Mirror(Mirror { ks })),
        1 => prop_oneof![1 => Just(1.0f32), 1 => Just(1.5f32), 4 => 1.0f32..=3.0]
            .prop_map(|ior| Material::Dielectric(Dielectric { ior })),
    ]
    .boxed()
}

/// `(kd, ks, exponent)` of the non-Dirac materials (Lambert as Phong without a lobe).
fn lobes(m: &Material) -> Option<(Vec3, Vec3, f32)> {
    match m {
        Material::Lambert(l) => Some((l.kd, Vec3::ZERO, 0.0)),
        Material::Phong(p) => Some((p.kd, p.ks, p.exponent)),
        _ => None,
    }
}

fn reflect(w: Vec3, n: Vec3) -> Vec3 {
    2.0 * w.dot(n) * n - w
}

/// The normal on the side of `w` (materials are two-sided).
fn front(n: Vec3, w: Vec3) -> Vec3 {
    if n.dot(w) < 0.0 {
        -n
    } else {
        n
    }
}

fn finite_nonnegative(c: Vec3) -> bool {
    c.is_finite() && c.min_element() >= 0.0
}

/// Relative f32 rounding bound of `cos^n(alpha)` at `d = 1 - cos(alpha)`, as derived in
/// tests/materials.rs: the mirror vector and the chord carry about 8 ulp absolute per component,
/// so `d` is off by `8 eps sqrt(2d) + 4 eps d`, and `ln cos^n` by `n / (1 - d)` times that.
fn cos_pow_rounding(n: f64, d: f64) -> f64 {
    if d >= 1.0 {
        return 0.0;
    }
    (8.0 * (2.0 * d).sqrt() + 4.0 * d) * f32::EPSILON as f64 * n / (1.0 - d)
}

#[derive(Clone, Debug)]
struct SampleCase {
    m: Material,
    n: Vec3,
    wo: Vec3,
    u: Vec2,
    u_lobe: f32,
}

fn sample_case() -> impl Strategy<Value = SampleCase> {
    (
        material(),
        normal_and_direction(),
        unit_interval(),
        unit_interval(),
        unit_interval(),
    )
        .prop_map(|(m, (n, wo), u0, u1, u_lobe)| SampleCase {
            m,
            n,
            wo,
            u: Vec2::new(u0, u1),
            u_lobe,
        })
}

fn check_sample(c: &SampleCase) -> Result<(), String> {
    let SampleCase {
        m,
        n,
        wo,
        u,
        u_lobe,
    } = c.clone();
    let s = catch_unwind(AssertUnwindSafe(|| sample(&m, n, wo, u, u_lobe)))
        .map_err(|_| "sample panicked".to_string())?;
    let cos_o = n.dot(wo);
    let Some(s) = s else {
        // Lambert samples the hemisphere of wo's side, where its pdf is positive everywhere:
        // nothing to reject unless wo has no side.
        if matches!(m, Material::Lambert(_)) && cos_o != 0.0 {
            return Err("Lambert returned no sample".into());
        }
        return Ok(());
    };
    if !(s.wi.is_finite() && (s.wi.length() - 1.0).abs() < 1e-4) {
        return Err(format!("wi not unit: {s:?}"));
    }
    if !(s.pdf.is_finite() && s.pdf > 0.0) {
        return Err(format!("pdf not positive: {s:?}"));
    }
    if !finite_nonnegative(s.weight) {
        return Err(format!("weight not finite and non-negative: {s:?}"));
    }
    if s.dirac != m.is_dirac() {
        return Err(format!("dirac flag {} for {m:?}", s.dirac));
    }
    let cos_i = n.dot(s.wi);
    let nf = front(n, wo);
    match &m {
        Material::Mirror(mirror) => {
            // The reflection about the normal, weight ks, chosen with probability 1.
            let r = reflect(wo, nf);
            if (s.wi - r).length() > 1e-5 || s.weight != mirror.ks || s.pdf != 1.0 {
                return Err(format!("mirror sample {s:?}, reflection {r}"));
            }
        }
        Material::Dielectric(glass) => check_dielectric(glass, n, wo, &s)?,
        _ => {
            let (kd, ks, e) = lobes(&m).unwrap();
            // Non-Dirac materials reflect only: wi on the side of wo (NaN is not).
            let same_side = cos_i * cos_o > 0.0;
            if !same_side {
                return Err(format!("wi {} not on the side of wo: {s:?}", s.wi));
            }
            let pdf = m.pdf(n, s.wi, wo);
            let f = m.eval(n, s.wi, wo);
            // The sampler may use the cosine before the rotation to world space, pdf() the one
            // after; the two differ by a few ulp absolute (a rotation by an f32 orthonormal frame:
            // about 4 eps per component), so the diffuse part of the pdf by 4 eps/pi. Twice that,
            // plus 1e-6 relative for the f64 -> f32 rounding of the mixture.
            if (s.pdf - pdf).abs() > 1e-6 * pdf + 8.0 * EPS * FRAC_1_PI {
                return Err(format!("sample pdf {} but pdf() {pdf}: {s:?}", s.pdf));
            }
            // weight = f cos / pdf. Recomputed with pdf() and the world cosine, the Lambert ratio
            // (kd/pi) c / (c/pi) is kd to a few ulp; Phong computes exactly this expression.
            let w = f * cos_i.abs() / pdf;
            if ((s.weight - w).abs() - 1e-5 * w.max(s.weight)).max_element() > 0.0 {
                return Err(format!("weight {} but eval*cos/pdf {w}: {s:?}", s.weight));
            }
            // Bounds. Lambert: f cos / pdf = (kd/pi) cos / (cos/pi) = kd exactly.
            // Phong: per channel j, with pd = D/(D+S), D = max kd, S = max ks, c = cos^e(alpha),
            //   weight_j = (kd_j cos/pi + ks_j (e+2)/(2pi) c cos)
            //            / (pd cos/pi + (1-pd) (e+1)/(2pi) c),
            // and (a1 + a2)/(b1 + b2) <= max(a1/b1, a2/b2), so
            //   weight_j <= max(kd_j / pd, ks_j (e+2) cos / ((1-pd) (e+1)))
            //            <= (D + S) (e+2)/(e+1)     (kd_j <= D, ks_j <= S, cos <= 1).
            // A term with a zero numerator is left out (its lobe may have probability 0).
            let bound = match &m {
                Material::Lambert(_) => kd,
                _ => {
                    let p = match &m {
                        Material::Phong(p) => p,
                        _ => unreachable!(),
                    };
                    let pd = p.diffuse_probability();
                    let ratio = (e as f64 + 2.0) / (e as f64 + 1.0);
                    let channel = |kd: f32, ks: f32| -> f32 {
                        let a = if kd > 0.0 { kd / pd } else { 0.0 };
                        let b = if ks > 0.0 {
                            (ks as f64 * ratio / (1.0 - pd) as f64) as f32
                        } else {
                            0.0
                        };
                        a.max(b)
                    };
                    Vec3::new(
                        channel(kd.x, ks.x),
                        channel(kd.y, ks.y),
                        channel(kd.z, ks.z),
                    )
                }
            };
            let lambert = matches!(m, Material::Lambert(_));
            if (lambert && s.weight != kd) || (s.weight - bound * (1.0 + 1e-5)).max_element() > 0.0
            {
                return Err(format!(
                    "weight {} above the bound {bound}: {s:?}",
                    s.weight
                ));
            }
        }
    }
    Ok(())
}

/// Dielectric: a reflection or a Snell refraction, and the two lobes' probabilities sum to 1.
fn check_dielectric(g: &Dielectric, n: Vec3, wo: Vec3, s: &BsdfSample) -> Result<(), String> {
    let nf = front(n, wo);
    // eta = eta_t / eta_i: entering when wo is on the outside (the side of n).
    let eta = if n.dot(wo) >= 0.0 { g.ior } else { 1.0 / g.ior };
    if s.weight != Vec3::ONE || s.pdf > 1.0 + EPS {
        return Err(format!("glass sample {s:?}"));
    }
    let reflection = reflect(wo, nf);
    // Told apart by direction, not by side: near grazing (n.wo ~ 1e-8) the computed reflection
    // -wo + 2 (n.wo) n can round onto the other side.
    if (s.wi - reflection).length() > 1e-5 {
        if nf.dot(s.wi) >= 0.0 {
            return Err(format!("neither reflection nor refraction: {s:?}"));
        }
        // Tangential components: wi_t = -wo_t / eta (Snell's law, in the plane of incidence).
        let tangent = |w: Vec3| w - nf.dot(w) * nf;
        let miss = (tangent(s.wi) + tangent(wo) / eta).length();
        if miss > 1e-5 {
            return Err(format!("refraction breaks Snell by {miss}: {s:?}"));
        }
    }
    // u_lobe = 0 picks reflection unless F = 0; the largest u_lobe picks refraction unless
    // F rounds above it. Either the two lobes differ and their probabilities F and 1 - F sum to
    // 1, or one lobe is certain.
    let a = sample(&Material::Dielectric(g.clone()), n, wo, Vec2::ZERO, 0.0);
    let b = sample(
        &Material::Dielectric(g.clone()),
        n,
        wo,
        Vec2::ZERO,
        ONE_MINUS,
    );
    let (Some(a), Some(b)) = (a, b) else {
        return Err("glass returned no sample".into());
    };
    let same = (a.wi - b.wi).length() < 1e-6;
    let ok = if same {
        a.pdf >= 1.0 - EPS && b.pdf >= 1.0 - EPS
    } else {
        (a.pdf + b.pdf - 1.0).abs() <= 2.0 * EPS
    };
    if !ok {
        return Err(format!(
            "lobe probabilities {} and {}: {a:?} {b:?}",
            a.pdf, b.pdf
        ));
    }
    Ok(())
}

#[derive(Clone, Debug)]
struct PairCase {
    m: Material,
    n: Vec3,
    wi: Vec3,
    wo: Vec3,
}

/// `wi` relative to `n` like `wo`, or near the mirror of `wo` (so sharp lobes are exercised).
fn pair_case() -> impl Strategy<Value = PairCase> {
    (
        material(),
        normal_and_direction(),
        prop_oneof![
            2 => any_direction().prop_map(Some),
            1 => Just(None),
        ],
        any_direction(),
        select(&[0.0f32, 1e-7, 1e-5, 1e-3, 1e-1][..]),
        any::<bool>(),
    )
        .prop_map(|(m, (n, wo), wi, jitter, amount, swap)| {
            let wi = wi.unwrap_or_else(|| {
                // The mirror direction, moved by `amount` towards a random direction.
                let r = reflect(wo, front(n, wo)).normalize();
                (r + jitter * amount).normalize()
            });
            let (wi, wo) = if swap { (wo, wi) } else { (wi, wo) };
            PairCase { m, n, wi, wo }
        })
}

fn check_pair(c: &PairCase) -> Result<(), String> {
    let PairCase { m, n, wi, wo } = c.clone();
    let (f, pdf, f_swapped) = catch_unwind(AssertUnwindSafe(|| {
        (m.eval(n, wi, wo), m.pdf(n, wi, wo), m.eval(n, wo, wi))
    }))
    .map_err(|_| "eval or pdf panicked".to_string())?;
    let pdf_ok = pdf.is_finite() && pdf >= 0.0;
    if !finite_nonnegative(f) || !pdf_ok {
        return Err(format!("eval {f}, pdf {pdf}"));
    }
    let Some((kd, ks, e)) = lobes(&m) else {
        // Dirac materials have neither a density nor a finite BRDF value.
        return if f == Vec3::ZERO && pdf == 0.0 {
            Ok(())
        } else {
            Err(format!("Dirac material: eval {f}, pdf {pdf}"))
        };
    };
    // No transmission, and no density below the surface.
    if n.dot(wi) * n.dot(wo) <= 0.0 && f != Vec3::ZERO {
        return Err(format!("eval {f} across the surface"));
    }
    if n.dot(wi) * n.dot(wo) < 0.0 && pdf != 0.0 {
        return Err(format!("pdf {pdf} across the surface"));
    }
    // Upper bounds from the formulas: f <= kd/pi + ks (e+2)/(2pi) (cos^e <= 1), and the pdf
    // <= pd/pi + (1-pd)(e+1)/(2pi); 1e-5 relative for rounding.
    let e64 = e as f64;
    let f_max = kd * FRAC_1_PI + ks * ((e64 + 2.0) / std::f64::consts::TAU) as f32;
    if (f - f_max * (1.0 + 1e-5)).max_element() > 0.0 {
        return Err(format!("eval {f} above its maximum {f_max}"));
    }
    let pd = match &m {
        Material::Phong(p) => p.diffuse_probability() as f64,
        _ => 1.0,
    };
    let pdf_max = pd / std::f64::consts::PI + (1.0 - pd) * (e64 + 1.0) / std::f64::consts::TAU;
    if pdf as f64 > pdf_max * (1.0 + 1e-5) {
        return Err(format!("pdf {pdf} above its maximum {pdf_max}"));
    }
    if matches!(m, Material::Lambert(_)) && f != Vec3::ZERO && f != kd * FRAC_1_PI {
        return Err(format!("Lambert eval {f}, expected kd/pi"));
    }
    // Reciprocity: 1e-5 relative plus the rounding of both evaluations of cos^e.
    let d = (wi.as_dvec3() - reflect(wo, front(n, wo)).as_dvec3()).length_squared() / 2.0;
    let tol = 1e-5 + 2.0 * cos_pow_rounding(e64, d);
    let diff = (f - f_swapped).abs().as_dvec3();
    if (diff - tol * f.max(f_swapped).as_dvec3()).max_element() > 1e-35 {
        return Err(format!("eval {f}, swapped {f_swapped} (tolerance {tol})"));
    }
    Ok(())
}

#[derive(Clone, Debug)]
struct AlbedoCase {
    m: Material,
    n: Vec3,
    wo: Vec3,
}

fn check_albedo(c: &AlbedoCase) -> Result<(), String> {
    let a = catch_unwind(AssertUnwindSafe(|| c.m.albedo(c.n, c.wo)))
        .map_err(|_| "albedo panicked".to_string())?;
    // lobe_energy is a quadrature "exact to about 1e-6"; 1e-5 allows for it.
    const TOL: f32 = 1e-5;
    let expected_max = match &c.m {
        Material::Lambert(l) => l.kd,
        Material::Phong(p) => p.kd + p.ks,
        Material::Mirror(r) => r.ks,
        Material::Dielectric(_) => Vec3::ONE,
        other => return Err(format!("no albedo bound for {other:?} (not generated)")),
    };
    let expected_min = match &c.m {
        Material::Phong(p) => p.kd,
        _ => expected_max,
    };
    let ok = a.is_finite()
        && a.min_element() >= 0.0
        && a.max_element() <= 1.0 + TOL
        && (a - expected_max).max_element() <= TOL
        && (expected_min - a).max_element() <= TOL;
    if ok {
        Ok(())
    } else {
        Err(format!(
            "albedo {a}, expected in [{expected_min}, {expected_max}]"
        ))
    }
}

#[test]
fn fuzz_material_sample() {
    run_property("material sample", 200_000, 0x5a3b1e, sample_case(), |c| {
        check_sample(&c)
    });
}

#[test]
fn fuzz_material_eval_and_pdf() {
    run_property("material eval/pdf", 200_000, 0xe7a1, pair_case(), |c| {
        check_pair(&c)
    });
}

#[test]
fn fuzz_material_albedo() {
    let case =
        (material(), normal_and_direction()).prop_map(|(m, (n, wo))| AlbedoCase { m, n, wo });
    run_property("material albedo", 20_000, 0xa1be, case, |c| {
        check_albedo(&c)
    });
}

// ---------------------------------------------------------------------------------------------
// Regressions: the bugs these properties found, as fixed inputs.
// ---------------------------------------------------------------------------------------------

/// Loads a copy of shipped scene `name` with `file` edited; returns the scene or the error text,
/// and the directory (kept alive while the caller looks at the result).
fn load_edited(
    name: &str,
    file: &str,
    edit: impl FnOnce(String) -> String,
) -> (Result<Scene, String>, tempfile::TempDir) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    let dir = tempfile::tempdir().unwrap();
    for f in [
        "scene.toml".to_string(),
        format!("{name}.obj"),
        format!("{name}.mtl"),
    ] {
        std::fs::copy(src.join(&f), dir.path().join(&f)).unwrap();
    }
    let path = dir.path().join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, edit(text)).unwrap();
    let result = load_scene(dir.path()).map_err(|e| format!("{e:#}"));
    (result, dir)
}

#[test]
fn regression_camera_frame_is_unit_for_tiny_and_huge_vectors() {
    // `normalize_or_zero` of a cross product of length 1e-21 gave right = 0.99974 (subnormal
    // squared length); of length 1e20 it gave zero, and the camera was refused as degenerate.
    for up in ["[0.0, 1e-21, 0.0]", "[0.0, 1e20, 0.0]"] {
        let (scene, _dir) = load_edited("cornell-empty", "scene.toml", |t| {
            t.replace("up = [0.0, 1.0, 0.0]", &format!("up = {up}"))
        });
        let c = scene.unwrap().camera;
        for v in [c.forward, c.right, c.up] {
            assert!((v.length() - 1.0).abs() < 1e-6, "up = {up}: {c:?}");
        }
    }
    // The same for forward: position and look_at 8e-23 apart.
    let (scene, _dir) = load_edited("cornell-empty", "scene.toml", |t| {
        t.replace("[278.0, 273.0, -800.0]", "[0.0, 0.0, -8e-23]")
            .replace("[278.0, 273.0, 0.0]", "[0.0, 0.0, 0.0]")
    });
    let c = scene.unwrap().camera;
    assert!((c.forward.length() - 1.0).abs() < 1e-6, "{c:?}");
}

#[test]
fn regression_point_light_denies_unknown_keys() {
    // [[point_light]] silently ignored unknown keys, unlike every other table of scene.toml.
    let (scene, _dir) = load_edited("cornell-closed-point", "scene.toml", |t| {
        t.replace("[[point_light]]", "[[point_light]]\nradius = 5.0")
    });
    let err = scene.unwrap_err();
    assert!(
        err.contains("scene.toml") && err.contains("radius"),
        "{err}"
    );
}

#[test]
fn regression_reference_errors_name_the_referencing_file() {
    // `mtllib` without a name made tobj ask for "", and the error named only the directory.
    let (scene, _dir) = load_edited("cornell-empty", "cornell-empty.obj", |t| {
        format!("mtllib\n{t}")
    });
    let err = scene.unwrap_err();
    assert!(err.contains("cornell-empty.obj: mtllib"), "{err}");
    // The same for `mesh = ""` in scene.toml.
    let (scene, _dir) = load_edited("cornell-empty", "scene.toml", |t| {
        t.replace("mesh = \"cornell-empty.obj\"", "mesh = \"\"")
    });
    let err = scene.unwrap_err();
    assert!(err.contains("scene.toml: mesh \"\""), "{err}");
}

#[test]
fn regression_vertex_weight_cannot_overflow() {
    // `v x y z w`: tobj divides by w; w = 1e-45 made an infinite position that passed the check
    // of the first three numbers.
    let (scene, _dir) = load_edited("cornell-empty", "cornell-empty.obj", |t| {
        t.replacen("v 552.8 0.0 0.0", "v 552.8 0.0 0.0 1e-45", 1)
    });
    let err = scene.unwrap_err();
    assert!(
        err.contains("cornell-empty.obj:5") && err.contains("w"),
        "{err}"
    );
    // A harmless weight still loads, and scales the vertex.
    let (scene, _dir) = load_edited("cornell-empty", "cornell-empty.obj", |t| {
        t.replacen("v 552.8 0.0 0.0", "v 1105.6 0.0 0.0 2", 1)
    });
    assert_eq!(scene.unwrap().positions[0], Vec3::new(552.8, 0.0, 0.0));
}

#[test]
fn regression_thin_triangle_has_a_unit_normal() {
    // A triangle whose f32 cross product has a subnormal squared length got |n| = 1.00034.
    let (scene, _dir) = load_edited("cornell-empty", "cornell-empty.obj", |t| {
        t.replacen("v 552.8 0.0 0.0", "v 1e-20 0.0 0.0", 1)
            .replacen("v 0.0 0.0 559.2", "v 0.0 0.0 0.05592", 1)
            .replacen("v 549.6 0.0 559.2", "v 0.05496 0.0 0.05592", 1)
    });
    let scene = scene.unwrap();
    for n in &scene.normals {
        assert!((n.length() - 1.0).abs() < 1e-6, "{n}");
    }
    assert!((scene.normals[0] - Vec3::Y).length() < 1e-6);
}

#[test]
fn regression_procedural_vertices_cannot_overflow() {
    // A finite center and radius can still put vertices beyond f32.
    let (scene, _dir) = load_edited("cornell-empty", "scene.toml", |t| {
        format!(
            "{t}\n[[procedural]]\nshape = \"displaced-sphere\"\nmaterial = \"white\"\n\
             center = [1.0, 1.0, 3e38]\nradius = 3e38\nsubdivisions = 0\n"
        )
    });
    let err = scene.unwrap_err();
    assert!(
        err.contains("scene.toml") && err.contains("procedural 0"),
        "{err}"
    );
}

#[test]
fn regression_face_indices_near_i64_limits_are_refused_with_their_line() {
    // tobj computes `vt * 2 + 1` and `vn * 3 + 2` without saturating: these indices overflowed
    // (a panic with overflow checks, as in `cargo test` without --release). They are now refused
    // before tobj sees them, with the line.
    for (extra, face) in [
        ("vt 0 0", "f 1/-9223372036854775807 2/1 3/1"),
        ("vt 0 0", "f 1/0 2/1 3/1"),
        ("vn 0 0 1", "f 1//9223372036854775807 2//1 3//1"),
        ("", "f 1 2 9223372036854775807"),
    ] {
        let (scene, _dir) = load_edited("cornell-empty", "cornell-empty.obj", |t| {
            format!("{t}\n{extra}\n{face}\n")
        });
        let err = scene.unwrap_err();
        // "has no" is the loader's own message; tobj's carries no line.
        assert!(
            err.contains("cornell-empty.obj:") && err.contains("has no"),
            "{face}: {err}"
        );
    }
    // Valid texture and normal indices, absolute and relative, still load.
    let (scene, _dir) = load_edited("cornell-empty", "cornell-empty.obj", |t| {
        format!("{t}\nvt 0 0\nvn 0 0 1\nv 1 1 1\nv 2 1 1\nv 1 2 1\nf -3/1/1 -2/-1/1 -1/1/-1\n")
    });
    assert_eq!(scene.unwrap().triangle_count(), 13);
}

#[test]
fn regression_grazing_wo_has_no_sample_and_no_density() {
    // With n.wo == 0 exactly, eval is zero (wo is on neither side), but Lambert sampled wi with
    // weight kd and both materials reported a positive pdf.
    let (n, wo) = (Vec3::Y, Vec3::X);
    let wi = Vec3::new(0.0, 1.0, 1.0).normalize();
    let materials = [
        Material::Lambert(Lambert {
            kd: Vec3::splat(0.5),
        }),
        Material::Phong(Phong {
            kd: Vec3::splat(0.3),
            ks: Vec3::splat(0.4),
            exponent: 50.0,
        }),
    ];
    for m in &materials {
        assert_eq!(m.eval(n, wi, wo), Vec3::ZERO, "{m:?}");
        assert_eq!(m.pdf(n, wi, wo), 0.0, "{m:?}");
        for u in [Vec2::ZERO, Vec2::splat(0.5), Vec2::splat(ONE_MINUS)] {
            for u_lobe in [0.0, ONE_MINUS] {
                assert!(sample(m, n, wo, u, u_lobe).is_none(), "{m:?}");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The Mitsuba XML and PLY readers.
// ---------------------------------------------------------------------------------------------

/// An edit of the XML file (0) or the PLY mesh (1).
#[derive(Clone, Debug)]
enum MitsubaEdit {
    /// Replace the `k`-th number (modulo their count) by a token.
    Number(usize, usize, String),
    /// Replace the `k`-th word by a token.
    Word(usize, usize, String),
    /// Set the byte at this fraction of the file.
    Byte(usize, f64, u8),
    /// Cut the file at this fraction.
    Truncate(usize, f64),
    /// Delete or repeat line `k`.
    DeleteLine(usize, usize),
    RepeatLine(usize, usize),
    /// Certainly invalid: a face index beyond the vertices, a `ref` to no element.
    FaceOutOfRange(usize),
    MissingRef,
}

const MITSUBA_WORDS: &[&str] = &[
    "",
    "<",
    ">",
    "&",
    "\"",
    "$",
    "$spp",
    "$nothing",
    "scene",
    "shape",
    "bsdf",
    "ref",
    "twosided",
    "diffuse",
    "plastic",
    "principled",
    "rectangle",
    "sphere",
    "cube",
    "obj",
    "ply",
    "white",
    "red",
    "light",
    "to_world",
    "lookat",
    "matrix",
    "scale",
    "rotate",
    "translate",
    "fov_axis",
    "diagonal",
    "area",
    "point",
    "radiance",
    "filename",
    "block.ply",
    "nothing.ply",
    "face_normals",
    "true",
    "false",
    "element",
    "property",
    "list",
    "uchar",
    "double",
    "vertex",
    "face",
    "end_header",
    "binary_big_endian",
    "ascii",
];

fn mitsuba_edit() -> BoxedStrategy<MitsubaEdit> {
    let file = 0..2usize;
    prop_oneof![
        4 => (file.clone(), any::<usize>(), select(NUMBERS)).prop_map(|(f, k, t)| MitsubaEdit::Number(f, k, t.to_string())),
        2 => (file.clone(), any::<usize>(), select(FACE_TOKENS)).prop_map(|(f, k, t)| MitsubaEdit::Number(f, k, t.to_string())),
        3 => (file.clone(), any::<usize>(), select(MITSUBA_WORDS)).prop_map(|(f, k, t)| MitsubaEdit::Word(f, k, t.to_string())),
        2 => (file.clone(), 0.0..1.0f64, any::<u8>()).prop_map(|(f, x, b)| MitsubaEdit::Byte(f, x, b)),
        1 => (file.clone(), 0.0..1.0f64).prop_map(|(f, x)| MitsubaEdit::Truncate(f, x)),
        1 => (file.clone(), any::<usize>()).prop_map(|(f, k)| MitsubaEdit::DeleteLine(f, k)),
        1 => (file, any::<usize>()).prop_map(|(f, k)| MitsubaEdit::RepeatLine(f, k)),
        1 => any::<usize>().prop_map(MitsubaEdit::FaceOutOfRange),
        1 => Just(MitsubaEdit::MissingRef),
    ]
    .boxed()
}

/// Applies an edit to the files (XML, ASCII PLY); returns whether the result is certainly
/// invalid.
fn apply_mitsuba(edit: &MitsubaEdit, files: &mut [Vec<u8>; 2]) -> bool {
    let replace_span = |bytes: &mut Vec<u8>, spans: Vec<Span>, k: usize, token: &str| {
        let text = String::from_utf8_lossy(bytes).into_owned();
        let mut lines: Vec<String> = text.split('\n').map(String::from).collect();
        if spans.is_empty() {
            return;
        }
        let s = &spans[k % spans.len()];
        lines[s.line].replace_range(s.start..s.end, token);
        *bytes = lines.join("\n").into_bytes();
    };
    let lines_of = |bytes: &[u8]| -> Vec<String> {
        String::from_utf8_lossy(bytes)
            .split('\n')
            .map(String::from)
            .collect()
    };
    match edit {
        MitsubaEdit::Number(f, k, t) => {
            let spans = numbers(&lines_of(&files[*f]));
            replace_span(&mut files[*f], spans, *k, t);
        }
        MitsubaEdit::Word(f, k, t) => {
            let spans = words(&lines_of(&files[*f]));
            replace_span(&mut files[*f], spans, *k, t);
        }
        MitsubaEdit::Byte(f, x, b) => {
            let n = files[*f].len();
            let i = ((n as f64 * x) as usize).min(n - 1);
            files[*f][i] = *b;
        }
        MitsubaEdit::Truncate(f, x) => {
            let n = files[*f].len();
            files[*f].truncate((n as f64 * x) as usize);
        }
        MitsubaEdit::DeleteLine(f, k) | MitsubaEdit::RepeatLine(f, k) => {
            let mut lines = lines_of(&files[*f]);
            let i = k % lines.len();
            if matches!(edit, MitsubaEdit::DeleteLine(..)) {
                lines.remove(i);
            } else {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            files[*f] = lines.join("\n").into_bytes();
        }
        MitsubaEdit::FaceOutOfRange(k) => {
            // The PLY's face lines are its last 12: "3 a b c"; index 8 is one past the end.
            let mut lines = lines_of(&files[1]);
            let faces: Vec<usize> = (0..lines.len())
                .filter(|&i| lines[i].starts_with("3 "))
                .collect();
            let i = faces[k % faces.len()];
            let mut w: Vec<String> = lines[i].split(' ').map(String::from).collect();
            w[1 + k % 3] = ["8", "9", "4294967295"][k / 3 % 3].to_string();
            lines[i] = w.join(" ");
            files[1] = lines.join("\n").into_bytes();
            return true;
        }
        MitsubaEdit::MissingRef => {
            let text = String::from_utf8_lossy(&files[0]).replacen(
                "<ref id=\"red\"/>",
                "<ref id=\"nothing\"/>",
                1,
            );
            files[0] = text.into_bytes();
            return true;
        }
    }
    false
}

#[test]
fn fuzz_mitsuba_reader() {
    const CASES: u32 = 1500;
    let hand = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/mitsuba-hand");
    let xml = std::fs::read_to_string(hand.join("scene.xml")).unwrap();
    let ply = std::fs::read(hand.join("block.ply")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("scene.xml"), &xml).unwrap();
    std::fs::write(dir.path().join("block.ply"), &ply).unwrap();
    check_scene(&load_scene(&dir.path().join("scene.xml")).unwrap()).unwrap();
    let refused = AtomicUsize::new(0);
    let accepted = AtomicUsize::new(0);
    let strategy = (mitsuba_edit(), any::<bool>());
    run_property(
        "mitsuba reader",
        CASES,
        0x3175b4,
        strategy,
        |(edit, approximate)| {
            let mut files = [xml.clone().into_bytes(), ply.clone()];
            let must_fail = apply_mitsuba(&edit, &mut files);
            let case = tempfile::tempdir().map_err(|e| e.to_string())?;
            let path = case.path().join("scene.xml");
            std::fs::write(&path, &files[0]).map_err(|e| e.to_string())?;
            std::fs::write(case.path().join("block.ply"), &files[1]).map_err(|e| e.to_string())?;
            let result = catch_unwind(AssertUnwindSafe(|| load_scene_with(&path, approximate)));
            let shown = || {
                String::from_utf8_lossy(
                    &files[if matches!(edit, MitsubaEdit::FaceOutOfRange(_)) {
                        1
                    } else {
                        0
                    }],
                )
                .into_owned()
            };
            match result {
                Err(_) => Err(format!("the reader panicked on {edit:?}:\n{}", shown())),
                Ok(Ok((scene, _))) => {
                    accepted.fetch_add(1, Ordering::Relaxed);
                    if must_fail {
                        return Err(format!("accepted an invalid scene ({edit:?})"));
                    }
                    check_scene(&scene).map_err(|e| format!("{e} after {edit:?}"))
                }
                Ok(Err(e)) => {
                    refused.fetch_add(1, Ordering::Relaxed);
                    let msg = format!("{e:#}");
                    if msg.contains("scene.xml") || msg.contains("block.ply") {
                        Ok(())
                    } else {
                        Err(format!("the error names no file: {msg} ({edit:?})"))
                    }
                }
            }
        },
    );
    let (a, r) = (accepted.into_inner(), refused.into_inner());
    println!("mitsuba reader: {a} accepted, {r} refused");
    assert!(
        a > 50 && r > 50,
        "{a} accepted, {r} refused: the edits test too little"
    );
}

#[test]
fn fuzz_ply_reader() {
    // Binary files: a mesh written by wisp, mutated byte-wise; parse_ply must not panic, and a
    // mesh it accepts has finite vertices and indices in range.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.ply");
    let positions: Vec<Vec3> = (0..20)
        .map(|i| Vec3::new(i as f32, (i * i) as f32, 1.0))
        .collect();
    let tris: Vec<[u32; 3]> = (0..18).map(|i| [i, i + 1, i + 2]).collect();
    wisp::scene::ply::write_ply(&path, &positions, &tris).unwrap();
    let base = std::fs::read(&path).unwrap();
    let header_end = base.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let strategy = (
        proptest::collection::vec((any::<Index>(), any::<u8>()), 1..4),
        any::<Index>(),
        any::<bool>(),
    );
    run_property(
        "ply reader",
        3000,
        0x91e5,
        strategy,
        |(flips, cut, truncate)| {
            let mut bytes = base.clone();
            for (i, b) in &flips {
                // Mostly the body, whose every byte is data; sometimes the header.
                let at = i.index(bytes.len());
                bytes[at] = *b;
            }
            if truncate {
                bytes.truncate(cut.index(bytes.len()));
            }
            match catch_unwind(AssertUnwindSafe(|| {
                wisp::scene::ply::parse_ply(&bytes, "m.ply")
            })) {
                Err(_) => Err(format!(
                    "parse_ply panicked on {flips:?} (header ends at {header_end})"
                )),
                Ok(Ok(mesh)) => {
                    if !mesh.positions.iter().all(|p| p.is_finite()) {
                        return Err("a non-finite vertex was accepted".into());
                    }
                    if mesh
                        .triangles
                        .iter()
                        .flatten()
                        .any(|&i| i as usize >= mesh.positions.len())
                    {
                        return Err("an index out of range was accepted".into());
                    }
                    Ok(())
                }
                Ok(Err(e)) => {
                    let msg = format!("{e:#}");
                    if msg.starts_with("m.ply") {
                        Ok(())
                    } else {
                        Err(format!("the error does not name the file: {msg}"))
                    }
                }
            }
        },
    );
}
