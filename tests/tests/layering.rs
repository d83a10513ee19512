//! The crates' layering, read from the sources and `cargo metadata`: no
//! crate depends on the program (`omnisurf`), and within each crate no
//! two sibling modules use each other, directly or round a longer loop.
//! A module using its own parent or child is not a loop (that is the
//! module tree); `a::x` using `b::y` is an edge from `a` to `b`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Every workspace package: (name, source directory, what it depends on).
fn packages() -> Vec<(String, PathBuf, Vec<String>)> {
    let out = Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(workspace_root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let manifest = PathBuf::from(p["manifest_path"].as_str().unwrap());
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].is_null())
                .map(|d| d["name"].as_str().unwrap().to_string())
                .collect();
            (
                p["name"].as_str().unwrap().to_string(),
                manifest.parent().unwrap().join("src"),
                deps,
            )
        })
        .collect()
}

#[test]
fn no_crate_depends_on_the_program() {
    let all = packages();
    assert!(all.len() > 10, "{} packages", all.len());
    for (name, _, deps) in &all {
        assert!(
            !deps.iter().any(|d| d == "omnisurf"),
            "{name} depends on the program"
        );
    }
}

/// The module path of a source file under `src` (`a/b.rs` and `a/b/mod.rs`
/// are `a::b`; `lib.rs`, `main.rs` and `bin/*.rs` are the root).
fn module_of(src: &Path, file: &Path) -> Option<Vec<String>> {
    let rel = file.strip_prefix(src).ok()?;
    let mut parts: Vec<String> = rel
        .iter()
        .map(|c| c.to_string_lossy().into_owned())
        .collect();
    if parts.first().is_some_and(|p| p == "bin") {
        return None;
    }
    let last = parts.pop()?;
    let stem = last.strip_suffix(".rs")?;
    if !matches!(stem, "lib" | "main" | "mod") {
        parts.push(stem.to_string());
    }
    Some(parts)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without comments and string literals.
fn code_of(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && b.get(i + 2) == Some(&b'\'') {
            // A char literal such as '{' (lifetimes have no closing quote).
            i += 3;
        } else {
            out.push(char::from(b[i]));
            i += 1;
        }
    }
    out
}

/// Every path in `code` that starts at `crate`, `super` or `self`, with
/// `use` trees (`a::{b, c::d}`) spread out: as segments.
fn paths_in(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let chars: Vec<char> = code.chars().collect();
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut i = 0;
    while i < chars.len() {
        let start_ok = i == 0 || !(ident(chars[i - 1]) || chars[i - 1] == ':');
        let word: String = chars[i..].iter().take_while(|&&c| ident(c)).collect();
        if start_ok && matches!(word.as_str(), "crate" | "super" | "self") {
            let (paths, end) = tree(&chars, i);
            out.extend(paths);
            i = end.max(i + 1);
        } else {
            i += word.len().max(1);
        }
    }
    out
}

/// The paths of the use tree or path starting at `chars[i]`, and where it ends.
fn tree(chars: &[char], mut i: usize) -> (Vec<Vec<String>>, usize) {
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut prefix = Vec::new();
    loop {
        while i < chars.len() && chars[i].is_whitespace() {
            i += 1;
        }
        if chars.get(i) == Some(&'{') {
            let mut all = Vec::new();
            i += 1;
            loop {
                while i < chars.len() && (chars[i].is_whitespace() || chars[i] == ',') {
                    i += 1;
                }
                if i >= chars.len() || chars[i] == '}' {
                    break;
                }
                let (inner, end) = tree(chars, i);
                for p in inner {
                    let mut q = prefix.clone();
                    q.extend(p);
                    all.push(q);
                }
                i = end.max(i + 1);
            }
            return (all, i + 1);
        }
        let word: String = chars[i..].iter().take_while(|&&c| ident(c)).collect();
        if word.is_empty() {
            return (vec![prefix], i);
        }
        i += word.len();
        prefix.push(word);
        if chars.get(i) == Some(&':') && chars.get(i + 1) == Some(&':') {
            i += 2;
        } else {
            return (vec![prefix], i);
        }
    }
}

/// The module a path from module `here` names: the longest known module
/// its segments lead to.
fn target(here: &[String], path: &[String], modules: &BTreeSet<Vec<String>>) -> Vec<String> {
    let mut at: Vec<String> = here.to_vec();
    let mut rest = path;
    match rest.first().map(String::as_str) {
        Some("crate") => at.clear(),
        Some("self") => {}
        Some("super") => {}
        _ => return at,
    }
    while let Some(first) = rest.first() {
        match first.as_str() {
            "crate" | "self" => {}
            "super" => {
                at.pop();
            }
            name => {
                let mut next = at.clone();
                next.push(name.to_string());
                if !modules.contains(&next) {
                    break;
                }
                at = next;
            }
        }
        rest = &rest[1..];
    }
    at
}

/// The sibling modules an edge from `a` to `b` joins (under their lowest
/// common ancestor), or none where one lies inside the other.
fn siblings(a: &[String], b: &[String]) -> Option<(Vec<String>, Vec<String>)> {
    let common = a.iter().zip(b).take_while(|(x, y)| x == y).count();
    if common == a.len() || common == b.len() {
        return None;
    }
    Some((a[..=common].to_vec(), b[..=common].to_vec()))
}

/// A loop in `edges`, if there is one (depth-first search).
fn find_loop(edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Option<Vec<Vec<String>>> {
    fn visit(
        n: &Vec<String>,
        edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        state: &mut BTreeMap<Vec<String>, u8>,
        stack: &mut Vec<Vec<String>>,
    ) -> Option<Vec<Vec<String>>> {
        state.insert(n.clone(), 1);
        stack.push(n.clone());
        for m in edges.get(n).into_iter().flatten() {
            match state.get(m).copied().unwrap_or(0) {
                1 => {
                    let from = stack.iter().position(|s| s == m).unwrap_or(0);
                    let mut cycle = stack[from..].to_vec();
                    cycle.push(m.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(m, edges, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.clone(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in edges.keys() {
        if state.get(n).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(n, edges, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

/// The sibling-module edges of the crate whose sources are in `src`.
fn module_edges(src: &Path) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let of: Vec<(Vec<String>, String)> = files
        .iter()
        .filter_map(|f| Some((module_of(src, f)?, std::fs::read_to_string(f).ok()?)))
        .collect();
    let modules: BTreeSet<Vec<String>> = of.iter().map(|(m, _)| m.clone()).collect();
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (here, text) in &of {
        for path in paths_in(&code_of(text)) {
            let there = target(here, &path, &modules);
            if let Some((a, b)) = siblings(here, &there) {
                edges.entry(a).or_default().insert(b);
            }
        }
    }
    edges
}

#[test]
fn no_two_sibling_modules_use_each_other() {
    let mut checked = 0;
    let mut loops = Vec::new();
    for (name, src, _) in packages() {
        let edges = module_edges(&src);
        checked += 1;
        if let Some(cycle) = find_loop(&edges) {
            let names: Vec<String> = cycle.iter().map(|m| m.join("::")).collect();
            loops.push(format!("{name}: {}", names.join(" -> ")));
        }
    }
    assert!(checked > 10, "{checked} crates");
    assert!(loops.is_empty(), "module loops:\n{}", loops.join("\n"));
}

#[test]
fn a_loop_between_siblings_is_found_and_a_parent_child_use_is_not_one() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    std::fs::create_dir_all(src.join("a")).unwrap();
    std::fs::write(src.join("lib.rs"), "mod a; mod b; use a::X;").unwrap();
    // a uses its child and its parent: no loop; a::inner uses b.
    std::fs::write(
        src.join("a.rs"),
        "mod inner; use self::inner::Y; use super::Z;",
    )
    .unwrap();
    std::fs::write(
        src.join("a/inner.rs"),
        "use crate::{b::W, a::Q}; // crate::c::V",
    )
    .unwrap();
    std::fs::write(
        src.join("b.rs"),
        "pub struct W; fn f() { let s = \"crate::a\"; }",
    )
    .unwrap();
    assert!(find_loop(&module_edges(src)).is_none());
    // b uses a through a path in code: a loop a -> b -> a.
    std::fs::write(src.join("b.rs"), "fn f() -> crate::a::X { todo!() }").unwrap();
    let cycle = find_loop(&module_edges(src)).expect("a loop");
    let names: Vec<String> = cycle.iter().map(|m| m.join("::")).collect();
    assert!(
        names == ["a", "b", "a"] || names == ["b", "a", "b"],
        "{names:?}"
    );
}
