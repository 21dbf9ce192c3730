//! The house rules (ARCHITECTURE.md), checked on the source so CI keeps them:
//! - the layers import only downwards, with the named exceptions;
//! - no import circles between files (a folder's own files may refer to each other, as Rust's
//!   parent and child modules do);
//! - `src/main.rs` stays a thin front door, and no function (Rust or WGSL) is longer than
//!   150 lines, except the declarative outcome column table;
//! - errors are typed below the front door (`anyhow` only in `src/cli` and `src/main.rs`).
//!
//! The source is read as text: every `crate::` path (in `use` trees and inline), `super::`,
//! `self::` and child-module paths, and `dpmc::` in the binary, resolved to the file that
//! defines the module.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

mod common;

/// The layers, lowest first; a module may import its own layer's and lower layers' modules.
const LAYERS: [&[&str]; 11] = [
    &["io", "progress", "units", "rng"],
    &["hydro"],
    &["outcome", "model"],
    &["scenario"],
    &["campaign", "backend"],
    &["stats"],
    &["report"],
    &["run"],
    &["study"],
    &["cli"],
    &["main"],
];

/// Imports that run back up, each with its reason (ARCHITECTURE.md repeats them).
const UPWARD: [(&str, &str, &str); 0] = [];

/// The layer rules the issue states, as (module, modules it must not import).
const FORBIDDEN: [(&str, &[&str]); 6] = [
    ("backend", &["campaign", "run", "report", "stats", "study", "cli"]),
    (
        "model",
        &[
            "backend", "run", "report", "cli", "campaign", "scenario", "stats", "study",
        ],
    ),
    (
        "stats",
        &["backend", "campaign", "run", "report", "study", "cli", "hydro"],
    ),
    ("campaign", &["study", "run", "backend", "stats", "report", "cli"]),
    ("study", &["campaign", "cli"]),
    ("run", &["campaign", "study", "cli"]),
];

const MAX_FUNCTION_LINES: usize = 150;
const MAX_MAIN_LINES: usize = 100;
/// Declarative tables exempt from the function length (file, function).
const TABLES: [(&str, &str); 1] = [("outcome.rs", "build_table")];

fn src() -> PathBuf {
    common::repo().join("src")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a file: `src/run/mod.rs` -> [run], `src/run/store.rs` -> [run, store];
/// the binary's files start with `cli` (and `main.rs` is [main]).
fn module_of(file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src()).unwrap();
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let last = parts.pop().unwrap();
    if last == "lib.rs" {
        return vec![];
    }
    if last != "mod.rs" {
        parts.push(last.trim_end_matches(".rs").to_string());
    }
    parts
}

/// The file defining module `path` (the longest prefix that is a module file) and whether the
/// whole path was a module.
fn file_of(path: &[String]) -> Option<PathBuf> {
    let mut best = None;
    let mut dir = src();
    for (i, seg) in path.iter().enumerate() {
        let (file, folder) = (dir.join(format!("{seg}.rs")), dir.join(seg).join("mod.rs"));
        if folder.exists() {
            best = Some(folder);
        } else if file.exists() {
            best = Some(file);
        } else {
            break;
        }
        dir = dir.join(seg);
        if i == path.len() - 1 {
            break;
        }
    }
    best
}

/// Source text without comments and string literals (so paths in docs and messages are not
/// imports).
fn code_only(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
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
        } else if b[i] == b'r' && (b.get(i + 1) == Some(&b'"') || b.get(i + 1) == Some(&b'#')) && !is_ident(b, i) {
            // raw string r"..." or r#"..."#
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&b'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&b'"') {
                out.push('r');
                i += 1;
                continue;
            }
            j += 1;
            let close: Vec<u8> = std::iter::once(b'"').chain(std::iter::repeat_n(b'#', hashes)).collect();
            while j < b.len() && !b[j..].starts_with(&close) {
                j += 1;
            }
            i = j + close.len();
            out.push_str("\"\"");
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && b.get(i + 2) == Some(&b'\'') {
            out.push_str("' '");
            i += 3;
        } else if b[i] == b'\'' && b.get(i + 1) == Some(&b'\\') {
            i += 2;
            while i < b.len() && b[i] != b'\'' {
                i += 1;
            }
            i += 1;
            out.push_str("' '");
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

fn is_ident(b: &[u8], i: usize) -> bool {
    i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')
}

/// Every path a file names: `use` trees expanded, and inline `crate::a::b` paths.
fn paths_in(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    // use trees
    let mut rest = code;
    while let Some(i) = find_word(rest, "use") {
        let after = &rest[i + 3..];
        let end = after.find(';').unwrap_or(after.len());
        expand_tree(after[..end].trim(), &mut Vec::new(), &mut out);
        rest = &after[end..];
    }
    // inline paths
    for prefix in ["crate::", "dpmc::", "super::"] {
        let mut rest = code;
        while let Some(i) = rest.find(prefix) {
            let before = rest[..i].chars().last();
            let after = &rest[i..];
            if before.is_none_or(|c| !(c.is_alphanumeric() || c == '_' || c == ':')) {
                let segs: Vec<String> = after
                    .split("::")
                    .map_while(|s| {
                        let id: String = s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                        (!id.is_empty() && id.len() == s.len().min(id.len())).then_some(id)
                    })
                    .collect();
                // stop at the first segment that does not continue with `::`
                let mut path = Vec::new();
                let mut cursor = after;
                for s in segs {
                    path.push(s.clone());
                    cursor = &cursor[s.len()..];
                    if !cursor.starts_with("::") {
                        break;
                    }
                    cursor = &cursor[2..];
                }
                out.push(path);
            }
            rest = &rest[i + prefix.len()..];
        }
    }
    out
}

fn find_word(text: &str, word: &str) -> Option<usize> {
    let b = text.as_bytes();
    let mut from = 0;
    while let Some(i) = text[from..].find(word) {
        let at = from + i;
        let ok_before = at == 0 || !(b[at - 1].is_ascii_alphanumeric() || b[at - 1] == b'_');
        let ok_after = b.get(at + word.len()).is_some_and(|c| c.is_ascii_whitespace());
        if ok_before && ok_after {
            return Some(at);
        }
        from = at + word.len();
    }
    None
}

/// Expand a use tree (`a::{b, c::{d}}`) into paths.
fn expand_tree(tree: &str, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    let tree = tree.trim();
    if let Some(open) = tree.find('{') {
        let head: Vec<String> = tree[..open]
            .split("::")
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .collect();
        let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
        let mut depth = 0;
        let mut start = 0;
        let mut parts = Vec::new();
        for (i, c) in inner.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    parts.push(&inner[start..i]);
                    start = i + 1;
                }
                _ => {}
            }
        }
        parts.push(&inner[start..]);
        let n = prefix.len();
        prefix.extend(head);
        for p in parts {
            if !p.trim().is_empty() {
                expand_tree(p, prefix, out);
            }
        }
        prefix.truncate(n);
    } else {
        let mut path = prefix.clone();
        let body = tree.split(" as ").next().unwrap_or(tree);
        path.extend(body.split("::").map(|s| s.trim().to_string()).filter(|s| !s.is_empty()));
        out.push(path);
    }
}

/// The file a path written in module `here` refers to, if it is in the crate (the binary's
/// `crate::` is `src/` too: its modules live in `src/cli`).
fn resolve(path: &[String], here: &[String], binary: bool) -> Option<PathBuf> {
    let first = path.first()?;
    let abs: Vec<String> = match first.as_str() {
        "crate" => path[1..].to_vec(),
        "dpmc" if binary => path[1..].to_vec(),
        "super" | "self" => {
            // `self` is the module itself, `super` its parent.
            let mut base = here.to_vec();
            let mut rest = path;
            while let Some(s) = rest.first() {
                match s.as_str() {
                    "super" => {
                        base.pop();
                    }
                    "self" => {}
                    _ => break,
                }
                rest = &rest[1..];
            }
            base.extend(rest.iter().cloned());
            base
        }
        _ => {
            // a child module of this one (`use store::PartialFile` in run/mod.rs)
            let mut child = here.to_vec();
            child.push(first.clone());
            if file_of(&child).is_some_and(|f| module_of(&f) == child) {
                child.extend(path[1..].iter().cloned());
                child
            } else {
                return None;
            }
        }
    };
    if abs.is_empty() {
        return None;
    }
    file_of(&abs)
}

struct Graph {
    /// file -> files it imports
    edges: BTreeMap<PathBuf, BTreeSet<PathBuf>>,
}

fn graph() -> Graph {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let mut edges: BTreeMap<PathBuf, BTreeSet<PathBuf>> = BTreeMap::new();
    for f in &files {
        let here = module_of(f);
        let binary = here.first().is_some_and(|m| m == "cli" || m == "main");
        let code = code_only(&std::fs::read_to_string(f).unwrap());
        let e = edges.entry(f.clone()).or_default();
        for p in paths_in(&code) {
            if let Some(t) = resolve(&p, &here, binary) {
                if &t != f {
                    e.insert(t);
                }
            }
        }
    }
    Graph { edges }
}

fn top(file: &Path) -> String {
    module_of(file).first().cloned().unwrap_or_else(|| "lib".into())
}

fn layer(module: &str) -> usize {
    LAYERS
        .iter()
        .position(|l| l.contains(&module))
        .unwrap_or_else(|| panic!("module `{module}` is in no layer of tests/architecture.rs"))
}

fn rel(p: &Path) -> String {
    p.strip_prefix(src()).unwrap().display().to_string()
}

/// Every top-level module is in a layer, and imports run downwards except the named ones.
#[test]
fn layers_import_only_downwards() {
    let g = graph();
    let mut upward = BTreeMap::new();
    let mut forbidden = Vec::new();
    for (from, tos) in &g.edges {
        let a = top(from);
        if a == "lib" {
            continue;
        }
        for to in tos {
            let b = top(to);
            if a == b || b == "lib" {
                continue;
            }
            if layer(&b) > layer(&a) {
                upward
                    .entry((a.clone(), b.clone()))
                    .or_insert_with(Vec::new)
                    .push(format!("{} -> {}", rel(from), rel(to)));
            }
            if let Some((_, banned)) = FORBIDDEN.iter().find(|(m, _)| *m == a) {
                if banned.contains(&b.as_str()) {
                    forbidden.push(format!("{} -> {} ({a} must not import {b})", rel(from), rel(to)));
                }
            }
        }
    }
    assert!(forbidden.is_empty(), "layer rules broken:\n{}", forbidden.join("\n"));
    let unexplained: Vec<String> = upward
        .iter()
        .filter(|((a, b), _)| !UPWARD.iter().any(|(x, y, _)| x == a && y == b))
        .flat_map(|(_, v)| v.clone())
        .collect();
    assert!(
        unexplained.is_empty(),
        "imports running back up:\n{}",
        unexplained.join("\n")
    );
    assert!(UPWARD.len() <= 2, "at most two imports may run back up");
    for (a, b, why) in UPWARD {
        assert!(
            upward.contains_key(&(a.to_string(), b.to_string())),
            "UPWARD names {a} -> {b} ({why}) but no such import remains: remove it"
        );
    }
}

/// No circle of imports between files, except within one folder (parent and child modules).
#[test]
fn no_import_circles() {
    let g = graph();
    let same_folder = |a: &Path, b: &Path| a.parent() == b.parent();
    // Tarjan's strongly connected components over the cross-folder edges.
    let nodes: Vec<&PathBuf> = g.edges.keys().collect();
    let index_of: BTreeMap<&PathBuf, usize> = nodes.iter().enumerate().map(|(i, n)| (*n, i)).collect();
    let adj: Vec<Vec<usize>> = nodes
        .iter()
        .map(|n| {
            g.edges[*n]
                .iter()
                .filter(|t| !same_folder(n, t))
                .filter_map(|t| index_of.get(t).copied())
                .collect()
        })
        .collect();
    let circles = strongly_connected(&adj);
    let named: Vec<String> = circles
        .iter()
        .map(|c| c.iter().map(|&i| rel(nodes[i])).collect::<Vec<_>>().join(" <-> "))
        .collect();
    assert!(named.is_empty(), "import circles:\n{}", named.join("\n"));
}

fn strongly_connected(adj: &[Vec<usize>]) -> Vec<Vec<usize>> {
    struct T<'a> {
        adj: &'a [Vec<usize>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        out: Vec<Vec<usize>>,
    }
    fn visit(t: &mut T, v: usize) {
        t.index[v] = Some(t.next);
        t.low[v] = t.next;
        t.next += 1;
        t.stack.push(v);
        t.on[v] = true;
        for &w in &t.adj[v] {
            match t.index[w] {
                None => {
                    visit(t, w);
                    t.low[v] = t.low[v].min(t.low[w]);
                }
                Some(iw) if t.on[w] => t.low[v] = t.low[v].min(iw),
                _ => {}
            }
        }
        if Some(t.low[v]) == t.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = t.stack.pop() {
                t.on[w] = false;
                comp.push(w);
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                t.out.push(comp);
            }
        }
    }
    let n = adj.len();
    let mut t = T {
        adj,
        index: vec![None; n],
        low: vec![0; n],
        on: vec![false; n],
        stack: Vec::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in 0..n {
        if t.index[v].is_none() {
            visit(&mut t, v);
        }
    }
    t.out
}

/// (name, first line, lines) of every function in `code` (Rust or WGSL): from its `fn` line to
/// the brace that closes its body.
fn functions(code: &str) -> Vec<(String, usize, usize)> {
    let lines: Vec<&str> = code.lines().collect();
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let t = l.trim_start();
        let Some(p) = find_word(t, "fn") else { continue };
        if !t[..p].split_whitespace().all(|w| {
            [
                "pub",
                "pub(crate)",
                "pub(super)",
                "const",
                "unsafe",
                "async",
                "extern",
                "@compute",
                "@vertex",
                "@fragment",
            ]
            .contains(&w)
                || w.starts_with("@workgroup_size")
        }) {
            continue;
        }
        let name: String = t[p + 2..]
            .trim_start()
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        // the body: from the first `{` after the signature to its match
        let mut depth = 0i32;
        let mut opened = false;
        let mut end = None;
        'scan: for (j, line) in lines.iter().enumerate().skip(i) {
            for c in line.chars() {
                match c {
                    '{' => {
                        depth += 1;
                        opened = true;
                    }
                    '}' => {
                        depth -= 1;
                        if opened && depth == 0 {
                            end = Some(j);
                            break 'scan;
                        }
                    }
                    ';' if !opened => break 'scan, // a declaration without a body
                    _ => {}
                }
            }
        }
        if let Some(e) = end {
            out.push((name, i + 1, e - i + 1));
        }
    }
    out
}

#[test]
fn functions_are_short_and_main_is_thin() {
    let main = std::fs::read_to_string(src().join("main.rs")).unwrap();
    assert!(
        main.lines().count() < MAX_MAIN_LINES,
        "src/main.rs has {} lines: it parses and dispatches; the work belongs in src/cli or the library",
        main.lines().count()
    );
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    for e in std::fs::read_dir(common::repo().join("shaders")).unwrap() {
        files.push(e.unwrap().path());
    }
    let mut long = Vec::new();
    for f in files {
        let code = code_only(&std::fs::read_to_string(&f).unwrap());
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        for (func, line, n) in functions(&code) {
            if n > MAX_FUNCTION_LINES && !TABLES.contains(&(name.as_str(), func.as_str())) {
                long.push(format!("{}:{line} fn {func}: {n} lines", f.display()));
            }
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FUNCTION_LINES} lines (split them into named steps):\n{}",
        long.join("\n")
    );
}

/// Errors are typed below the front door: `anyhow` only in the command line.
#[test]
fn anyhow_only_in_the_command_line() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let users: Vec<String> = files
        .iter()
        .filter(|f| !matches!(top(f).as_str(), "cli" | "main"))
        .filter(|f| code_only(&std::fs::read_to_string(f).unwrap()).contains("anyhow"))
        .map(|f| rel(f))
        .collect();
    assert!(
        users.is_empty(),
        "anyhow below the front door (use the module's error enum):\n{}",
        users.join("\n")
    );
}

/// The checker itself: it sees a planted upward import, a circle and a long function.
#[test]
fn the_checks_can_fail() {
    let code = code_only("use crate::{a::b, c::{d, e as f}};\n// crate::z::y\nlet s = \"crate::q\";\nfn g() {\n}\n");
    let paths = paths_in(&code);
    assert!(paths.contains(&vec!["crate".into(), "a".into(), "b".into()]));
    assert!(paths.contains(&vec!["crate".into(), "c".into(), "e".into()]));
    assert!(!paths
        .iter()
        .any(|p| p.contains(&"z".to_string()) || p.contains(&"q".to_string())));
    assert_eq!(strongly_connected(&[vec![1], vec![0], vec![]]).len(), 1);
    let body = format!("fn long() {{\n{}}}\n", "    x;\n".repeat(200));
    assert_eq!(functions(&body), vec![("long".to_string(), 1, 202)]);
    assert!(module_of(&src().join("run/mod.rs")) == vec!["run".to_string()]);
    assert_eq!(
        file_of(&["run".into(), "store".into(), "Journal".into()]),
        Some(src().join("run/store.rs"))
    );
}
