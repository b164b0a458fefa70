//! The library's import structure, as `src/lib.rs` states it: no circle among its files, and
//! no module importing from a layer above its own.
//!
//! Imports are read from the source text: `use` trees and paths written inline, starting with
//! `crate::`, `super::` or `self::`, each resolved to the file that defines the imported name
//! (following `pub use` re-exports, so that a module's facade does not hide who depends on
//! whom). A module's `mod.rs` may use its own submodules (collecting them is what it is for);
//! everything else a file takes counts. Test-only code (`#[cfg(test)]` modules and files) is left out: a unit test may reach
//! up to build its fixtures. The analysis is checked against planted faults first.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The library's layers, bottom first: a module may import from its own layer and those below.
const LAYERS: [&[&str]; 8] = [
    &[
        "geometry", "sampling", "stats", "options", "film", "texture", "input",
    ],
    &["accel"],
    &["material"],
    &["scene"],
    &["transport"],
    &["render"],
    &["report"],
    &["cli"],
];

/// A source file: its path (for messages), module path and text.
struct File {
    path: String,
    module: Vec<String>,
    text: String,
}

/// What the analysis found.
#[derive(Debug, Default)]
struct Findings {
    /// Groups of files that import each other in a circle.
    circles: Vec<Vec<String>>,
    /// `from -> to: name` imports that reach a higher layer.
    upward: Vec<String>,
    /// Files whose top-level module has no layer.
    unplaced: Vec<String>,
    /// Import edges found, `from -> to: names`.
    edges: Vec<String>,
}

/// The module path of a file under `src/`: `a/b.rs` and `a/b/mod.rs` are `a::b`, `lib.rs` the
/// crate root.
fn module_of(rel: &Path) -> Vec<String> {
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs").to_string();
    if stem != "mod" && stem != "lib" {
        parts.push(stem);
    }
    parts
}

/// The library's files (not the binary's `main.rs`), without those declared `#[cfg(test)]`.
fn library_files(src: &Path) -> Vec<File> {
    let mut paths = Vec::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "rs") {
                paths.push(p);
            }
        }
    }
    paths.sort();
    let mut files: Vec<File> = paths
        .iter()
        .filter(|p| p.file_name().is_some_and(|n| n != "main.rs"))
        .map(|p| {
            let rel = p.strip_prefix(src).unwrap();
            File {
                path: format!("src/{}", rel.display()),
                module: module_of(rel),
                text: std::fs::read_to_string(p).unwrap(),
            }
        })
        .collect();
    let test_only: BTreeSet<Vec<String>> = files
        .iter()
        .flat_map(|f| {
            test_only_children(&f.text)
                .into_iter()
                .map(|c| {
                    let mut m = f.module.clone();
                    m.push(c);
                    m
                })
                .collect::<Vec<_>>()
        })
        .collect();
    files.retain(|f| !test_only.iter().any(|t| f.module.starts_with(t)));
    files
}

/// Child modules declared `#[cfg(test)] (pub) mod NAME;`.
fn test_only_children(text: &str) -> Vec<String> {
    let lines: Vec<&str> = text.lines().map(str::trim).collect();
    lines
        .windows(2)
        .filter(|w| w[0] == "#[cfg(test)]")
        .filter_map(|w| {
            let decl = w[1].trim_start_matches("pub ").strip_prefix("mod ")?;
            decl.strip_suffix(';').map(|n| n.trim().to_string())
        })
        .collect()
}

/// The code of a file without comments, string literals' contents and `#[cfg(test)]` modules.
fn code_of(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        if line.trim() == "#[cfg(test)]" {
            // A test module runs to the end of the file (the crate's convention); a test-only
            // `mod x;` declaration is one line, which `library_files` has already handled.
            out.push_str("\n#[cfg(test)]\n");
            continue;
        }
        let mut in_string = false;
        let mut prev = ' ';
        let mut kept = String::new();
        for c in line.chars() {
            if !in_string && c == '/' && prev == '/' {
                kept.pop();
                break;
            }
            if c == '"' && prev != '\\' {
                in_string = !in_string;
            } else if !in_string {
                kept.push(c);
            }
            prev = c;
        }
        out.push_str(&kept);
        out.push('\n');
    }
    // Drop everything from a test module on.
    let mut code = String::new();
    let mut lines = out.lines().peekable();
    while let Some(l) = lines.next() {
        if l == "#[cfg(test)]" {
            if lines
                .peek()
                .is_some_and(|n| n.trim_start().starts_with("mod ") && n.contains('{'))
            {
                break;
            }
            continue;
        }
        code.push_str(l);
        code.push('\n');
    }
    code
}

/// The paths of a `use` tree (`a::{b, c::{d, e}}` gives `a::b`, `a::c::d`, `a::c::e`), each a
/// list of segments; `self` inside braces names the prefix itself.
fn expand_use_tree(tree: &str) -> Vec<Vec<String>> {
    fn expand(prefix: &[String], tree: &str, out: &mut Vec<Vec<String>>) {
        let tree = tree.trim();
        if tree.is_empty() {
            return;
        }
        if let Some(open) = tree.find('{') {
            let head: Vec<String> = tree[..open]
                .split("::")
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect();
            let mut base = prefix.to_vec();
            base.extend(head);
            let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
            let mut depth = 0;
            let mut start = 0;
            for (i, c) in inner.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        expand(&base, &inner[start..i], out);
                        start = i + 1;
                    }
                    _ => {}
                }
            }
            expand(&base, &inner[start..], out);
            return;
        }
        let item = tree.split(" as ").next().unwrap().trim();
        let mut path = prefix.to_vec();
        for s in item.split("::").map(str::trim).filter(|s| !s.is_empty()) {
            if s != "self" || path.is_empty() {
                path.push(s.to_string());
            }
        }
        out.push(path);
    }
    let mut out = Vec::new();
    expand(&[], tree, &mut out);
    out
}

/// Every `use` path and inline `crate::`/`super::`/`self::` path of `code`, and whether it
/// is a `pub use` (a re-export).
fn imports_of(code: &str) -> Vec<(Vec<String>, bool)> {
    let mut found = Vec::new();
    let mut rest = String::new();
    let mut i = 0;
    let bytes = code.as_bytes();
    while i < code.len() {
        let Some(c) = code[i..].chars().next() else {
            break;
        };
        let at_word = i == 0 || !(bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_');
        if at_word && code[i..].starts_with("use ") {
            let end = code[i..].find(';').map_or(code.len(), |e| i + e);
            let before = code[..i].trim_end();
            let public = before.ends_with("pub") || before.ends_with(')');
            for p in expand_use_tree(&code[i + 4..end]) {
                found.push((p, public));
            }
            i = end + 1;
            continue;
        }
        rest.push(c);
        i += c.len_utf8();
    }
    // Inline paths: `crate::a::b(...)`, `super::x::Y`.
    let chars: Vec<char> = rest.chars().collect();
    let mut k = 0;
    while k < chars.len() {
        let word_start = k == 0 || !(chars[k - 1].is_alphanumeric() || chars[k - 1] == '_');
        let tail: String = chars[k..chars.len().min(k + 7)].iter().collect();
        if word_start
            && (tail.starts_with("crate::")
                || tail.starts_with("super::")
                || tail.starts_with("self::"))
        {
            let mut end = k;
            while end < chars.len()
                && (chars[end].is_alphanumeric() || chars[end] == '_' || chars[end] == ':')
            {
                end += 1;
            }
            let path: String = chars[k..end].iter().collect();
            let segs: Vec<String> = path
                .split("::")
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect();
            found.push((segs, false));
            k = end;
            continue;
        }
        k += 1;
    }
    found
}

/// `path` (starting with `crate`, `super` or `self`) as an absolute module path, seen from
/// module `here`.
fn absolute(here: &[String], path: &[String]) -> Vec<String> {
    let mut base = here.to_vec();
    let mut segs = path.iter().peekable();
    match segs.peek().map(|s| s.as_str()) {
        Some("crate") => {
            base.clear();
            segs.next();
        }
        Some("self") => {
            segs.next();
        }
        _ => {}
    }
    while segs.peek().is_some_and(|s| *s == "super") {
        base.pop();
        segs.next();
    }
    base.extend(segs.cloned());
    base
}

/// Finds circles and upward imports among `files`.
fn analyze(files: &[File]) -> Findings {
    let by_module: BTreeMap<Vec<String>, usize> = files
        .iter()
        .enumerate()
        .map(|(i, f)| (f.module.clone(), i))
        .collect();
    let imports: Vec<Vec<(Vec<String>, bool)>> = files
        .iter()
        .map(|f| {
            imports_of(&code_of(&f.text))
                .into_iter()
                .filter_map(|(p, public)| {
                    let first = p.first()?.as_str();
                    if matches!(first, "crate" | "super" | "self") {
                        return Some((absolute(&f.module, &p), public));
                    }
                    // A path from a child module (`pub use lambert::Lambert;`); any other
                    // first segment names another crate.
                    let mut child = f.module.clone();
                    child.push(first.to_string());
                    by_module.contains_key(&child).then(|| {
                        let mut abs = f.module.clone();
                        abs.extend(p.iter().cloned());
                        (abs, public)
                    })
                })
                .collect()
        })
        .collect();
    // Re-exports: (module file, name) -> the absolute path it re-exports.
    let mut reexports: BTreeMap<(usize, String), Vec<String>> = BTreeMap::new();
    for (i, list) in imports.iter().enumerate() {
        for (p, public) in list {
            if *public {
                if let Some(name) = p.last() {
                    reexports.insert((i, name.clone()), p.clone());
                }
            }
        }
    }
    // The file that defines `path`'s item: the longest module prefix, then through its
    // re-exports (a bounded number of hops).
    let resolve = |path: &[String]| -> Option<(usize, String)> {
        let mut path = path.to_vec();
        for _ in 0..8 {
            let (len, file) = (0..=path.len())
                .rev()
                .find_map(|n| by_module.get(&path[..n]).map(|&f| (n, f)))?;
            let Some(name) = path.get(len) else {
                return Some((file, path.last().cloned().unwrap_or_default()));
            };
            match reexports.get(&(file, name.clone())) {
                Some(target) if target != &path[..=len] => {
                    let mut next = target.clone();
                    next.extend(path[len + 1..].iter().cloned());
                    path = next;
                }
                _ => return Some((file, name.clone())),
            }
        }
        None
    };
    let mut edges: BTreeMap<(usize, usize), BTreeSet<String>> = BTreeMap::new();
    for (from, list) in imports.iter().enumerate() {
        for (p, _) in list {
            if let Some((to, name)) = resolve(p) {
                // A module file may use its own submodules: collecting its children (and
                // naming their types in its own) is what a parent module is for. What
                // counts is what a file takes from outside its subtree.
                let (a, b) = (&files[from].module, &files[to].module);
                let owns = is_module_root(&files[from].path) && b.starts_with(a);
                if to != from && !owns {
                    edges.entry((from, to)).or_default().insert(name);
                }
            }
        }
    }
    let mut findings = Findings {
        edges: edges
            .iter()
            .map(|((from, to), names)| {
                let names: Vec<&str> = names.iter().map(String::as_str).collect();
                format!(
                    "{} -> {}: {}",
                    files[*from].path,
                    files[*to].path,
                    names.join(", ")
                )
            })
            .collect(),
        ..Findings::default()
    };
    let layer = |f: &File| {
        let top = f.module.first().map(String::as_str).unwrap_or("");
        LAYERS.iter().position(|l| l.contains(&top))
    };
    for f in files {
        if !f.module.is_empty() && layer(f).is_none() {
            findings.unplaced.push(f.path.clone());
        }
    }
    for ((from, to), names) in &edges {
        let (a, b) = (&files[*from], &files[*to]);
        if let (Some(la), Some(lb)) = (layer(a), layer(b)) {
            if lb > la {
                let names: Vec<&str> = names.iter().map(String::as_str).collect();
                findings
                    .upward
                    .push(format!("{} -> {}: {}", a.path, b.path, names.join(", ")));
            }
        }
    }
    // Circles: strongly connected components of more than one file (Tarjan).
    let n = files.len();
    let mut adjacency = vec![Vec::new(); n];
    for &(from, to) in edges.keys() {
        adjacency[from].push(to);
    }
    findings.circles = strongly_connected(&adjacency)
        .into_iter()
        .filter(|c| c.len() > 1)
        .map(|c| c.into_iter().map(|i| files[i].path.clone()).collect())
        .collect();
    findings
}

/// Whether `path` is a module's own file (`mod.rs` or `lib.rs`), whose submodules live
/// beneath it.
fn is_module_root(path: &str) -> bool {
    path.ends_with("/mod.rs") || path.ends_with("/lib.rs")
}

/// Tarjan's strongly connected components of a graph given by adjacency lists.
fn strongly_connected(adjacency: &[Vec<usize>]) -> Vec<Vec<usize>> {
    struct Walk<'a> {
        adjacency: &'a [Vec<usize>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on_stack: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        components: Vec<Vec<usize>>,
    }
    fn visit(w: &mut Walk, v: usize) {
        w.index[v] = Some(w.next);
        w.low[v] = w.next;
        w.next += 1;
        w.stack.push(v);
        w.on_stack[v] = true;
        for &u in &w.adjacency[v] {
            match w.index[u] {
                None => {
                    visit(w, u);
                    w.low[v] = w.low[v].min(w.low[u]);
                }
                Some(iu) if w.on_stack[u] => w.low[v] = w.low[v].min(iu),
                Some(_) => {}
            }
        }
        if Some(w.low[v]) == w.index[v] {
            let mut component = Vec::new();
            while let Some(u) = w.stack.pop() {
                w.on_stack[u] = false;
                component.push(u);
                if u == v {
                    break;
                }
            }
            component.sort();
            w.components.push(component);
        }
    }
    let n = adjacency.len();
    let mut w = Walk {
        adjacency,
        index: vec![None; n],
        low: vec![0; n],
        on_stack: vec![false; n],
        stack: Vec::new(),
        next: 0,
        components: Vec::new(),
    };
    for v in 0..n {
        if w.index[v].is_none() {
            visit(&mut w, v);
        }
    }
    w.components
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// A file planted into the tree: `path` under `src/` with `text`.
fn plant(files: &mut Vec<File>, path: &str, text: &str) {
    files.push(File {
        path: format!("src/{path}"),
        module: module_of(Path::new(path)),
        text: text.to_string(),
    });
}

#[test]
fn the_reader_resolves_use_trees_reexports_and_inline_paths() {
    assert_eq!(
        expand_use_tree("super::{self, a::{b, c as d}, e}"),
        vec![
            vec!["super".to_string()],
            vec!["super".into(), "a".into(), "b".into()],
            vec!["super".into(), "a".into(), "c".into()],
            vec!["super".into(), "e".into()],
        ]
    );
    let mut files = Vec::new();
    plant(&mut files, "lib.rs", "pub mod low;\npub mod high;\n");
    plant(
        &mut files,
        "geometry/mod.rs",
        "mod inner;\npub use inner::Thing;\n",
    );
    plant(&mut files, "geometry/inner.rs", "pub struct Thing;\n");
    plant(
        &mut files,
        "scene/mod.rs",
        "// use crate::report::Nothing; (a comment)\nfn f() { let s = \"crate::report::x\"; crate::geometry::Thing; }\n",
    );
    let findings = analyze(&files);
    // scene -> geometry/inner.rs through the facade's re-export (the facade's own use of its
    // child does not count); nothing from the comment or the string.
    assert_eq!(
        findings.edges,
        vec!["src/scene/mod.rs -> src/geometry/inner.rs: Thing".to_string()],
        "{findings:?}"
    );
    assert!(findings.upward.is_empty() && findings.circles.is_empty());
}

/// Positive controls: the check fails on a planted upward import (the foundation's sampling
/// module taking the scene type) and on a planted circle (two report files importing each
/// other), and names them.
#[test]
fn planted_faults_are_found() {
    let mut files = library_files(&src());
    plant(
        &mut files,
        "sampling/planted.rs",
        "use crate::scene::Scene;\npub fn f(_: &Scene) {}\n",
    );
    plant(
        &mut files,
        "report/planted_a.rs",
        "use super::planted_b::B;\npub struct A;\n",
    );
    plant(
        &mut files,
        "report/planted_b.rs",
        "use super::planted_a::A;\npub struct B;\n",
    );
    let findings = analyze(&files);
    assert!(
        findings
            .upward
            .iter()
            .any(|u| u.starts_with("src/sampling/planted.rs -> src/scene/mod.rs: Scene")),
        "{:?}",
        findings.upward
    );
    assert!(
        findings.circles.iter().any(|c| c
            == &vec![
                "src/report/planted_a.rs".to_string(),
                "src/report/planted_b.rs".to_string()
            ]),
        "{:?}",
        findings.circles
    );
}

#[test]
fn no_circle_and_no_upward_import() {
    let files = library_files(&src());
    assert!(files.len() > 50, "read only {} files", files.len());
    let findings = analyze(&files);
    assert!(
        findings.edges.len() > 100,
        "only {} import edges found",
        findings.edges.len()
    );
    let mut problems = Vec::new();
    if !findings.unplaced.is_empty() {
        problems.push(format!(
            "modules with no layer in LAYERS: {:?}",
            findings.unplaced
        ));
    }
    for u in &findings.upward {
        problems.push(format!("import from a higher layer: {u}"));
    }
    for c in &findings.circles {
        let ties: Vec<&String> = findings
            .edges
            .iter()
            .filter(|e| {
                let (from, to) = e.split_once(" -> ").unwrap();
                let to = to.split(':').next().unwrap();
                c.iter().any(|f| f == from) && c.iter().any(|f| f == to)
            })
            .collect();
        problems.push(format!(
            "files that import each other in a circle: {ties:#?}"
        ));
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
