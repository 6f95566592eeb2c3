//! The crate's modules import each other one way only: no cycle among the top-level modules,
//! among the files of one directory, or at any depth in between (docs/ARCHITECTURE.md, "Data
//! flows one way").
//!
//! How: every `crate::` and `super::` path in `src/` outside comments and test modules (the
//! brace groups of `use` trees expanded) is resolved to the deepest module it names; a file
//! then depends on that module unless it is one of its own ancestors (a child's `super::Item`
//! is how Rust reaches its parent's re-exports, not a dependency between peers). The graph is
//! collapsed to each depth in turn (depth 1: `planning`, `map`, ...; depth 2: `planning::search`,
//! ...) and must have no strongly connected component of two or more modules. A failure names
//! each edge of the cycle with a file that makes it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module path, e.g. `["planning", "search"]`.
type ModPath = Vec<String>;

/// Every `.rs` file under `dir`, sorted.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module a file defines (`src/a/b.rs` and `src/a/b/mod.rs` are both `a::b`).
fn module_of(src: &Path, file: &Path) -> ModPath {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: ModPath = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// Files that only hold tests (declared under `#[cfg(test)]` by their parent).
fn is_test_file(file: &Path) -> bool {
    let name = file.file_stem().unwrap().to_string_lossy();
    name == "tests" || name.starts_with("tests_") || name.ends_with("_tests")
}

/// The text without comments, string literals and `#[cfg(test)] mod name { .. }` blocks.
fn code_only(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            i += 2;
            while i < b.len() && !b[i..].starts_with(b"*/") {
                i += 1;
            }
            i += 2;
        } else if b[i] == b'r'
            && (i == 0 || !is_ident(b[i - 1] as char))
            && matches!(b.get(i + 1), Some(b'#' | b'"'))
        {
            // A raw string r"..." or r#"..."#: skip to the quote followed by as many #.
            let hashes = b[i + 1..].iter().take_while(|&&c| c == b'#').count();
            if b.get(i + 1 + hashes) != Some(&b'"') {
                out.push('r');
                i += 1;
                continue;
            }
            let close: Vec<u8> = std::iter::once(b'"')
                .chain(std::iter::repeat_n(b'#', hashes))
                .collect();
            i += 2 + hashes;
            while i < b.len() && !b[i..].starts_with(&close) {
                i += 1;
            }
            i += close.len();
            out.push_str("\"\"");
        } else if b[i] == b'"' {
            // A string literal (raw strings in src/ hold no `crate::` paths that matter).
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && b.get(i + 2) == Some(&b'\'') {
            // A char literal such as '{' (lifetimes have no closing quote two bytes on).
            i += 3;
        } else if b[i] == b'\'' && b.get(i + 1) == Some(&b'\\') && b.get(i + 3) == Some(&b'\'') {
            // An escaped char literal such as '\"'.
            i += 4;
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    strip_test_modules(&out)
}

fn strip_test_modules(code: &str) -> String {
    let mut out = String::new();
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let after = &rest[at + "#[cfg(test)]".len()..];
        let trimmed = after.trim_start();
        if let Some(m) = trimmed.strip_prefix("mod ")
            && let Some(open) = m.find(['{', ';'])
            && m.as_bytes()[open] == b'{'
        {
            let body = &m[open + 1..];
            let mut depth = 1;
            let mut end = body.len();
            for (j, c) in body.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            end = j + 1;
                            break;
                        }
                    }
                    _ => {}
                }
            }
            rest = &body[end..];
        } else {
            rest = after;
        }
    }
    out.push_str(rest);
    out
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The paths of a `use`-tree tail starting at `s` (after `prefix::`): `a::b`, `{a, b::{c, d}}`,
/// `*`. Returns the expanded paths (relative to the prefix) and the bytes consumed.
fn tree(s: &str) -> (Vec<Vec<String>>, usize) {
    let s_trim = s.trim_start();
    let skipped = s.len() - s_trim.len();
    if let Some(inner) = s_trim.strip_prefix('{') {
        let mut paths = Vec::new();
        let mut at = 0;
        loop {
            let rest = &inner[at..];
            let t = rest.trim_start();
            at += rest.len() - t.len();
            if t.starts_with('}') {
                at += 1;
                break;
            }
            if t.starts_with(',') {
                at += 1;
                continue;
            }
            if t.is_empty() {
                break;
            }
            let (sub, used) = tree(t);
            paths.extend(sub);
            at += used.max(1);
        }
        return (paths, skipped + 1 + at);
    }
    let ident_len = s_trim.find(|c: char| !is_ident(c)).unwrap_or(s_trim.len());
    if ident_len == 0 {
        return (
            vec![Vec::new()],
            skipped + s_trim.chars().next().map_or(0, char::len_utf8),
        );
    }
    let ident = s_trim[..ident_len].to_string();
    let after = &s_trim[ident_len..];
    if let Some(next) = after.strip_prefix("::") {
        let (subs, used) = tree(next);
        let paths = subs
            .into_iter()
            .map(|mut p| {
                p.insert(0, ident.clone());
                p
            })
            .collect();
        (paths, skipped + ident_len + 2 + used)
    } else {
        (vec![vec![ident]], skipped + ident_len)
    }
}

/// Every module path `code` (of module `me`) names through `crate::` or `super::`, absolute.
fn referenced_paths(code: &str, me: &[String]) -> Vec<ModPath> {
    let mut out = Vec::new();
    let bytes = code.as_bytes();
    let mut i = 0;
    while i < code.len() {
        let at_word_start = i == 0 || !is_ident(bytes[i - 1] as char);
        let rest = &code[i..];
        if at_word_start && (rest.starts_with("crate::") || rest.starts_with("super::")) {
            let (base, mut tail) = if let Some(t) = rest.strip_prefix("crate::") {
                (Vec::new(), t)
            } else {
                // `super` of a file module is its parent; each further `super::` goes up one.
                let mut levels = 0;
                let mut t = rest;
                while let Some(x) = t.strip_prefix("super::") {
                    levels += 1;
                    t = x;
                }
                let keep = me.len().saturating_sub(levels);
                (me[..keep].to_vec(), t)
            };
            if let Some(t) = tail.strip_prefix("self::") {
                tail = t;
            }
            let (paths, used) = tree(tail);
            for p in paths {
                let mut full = base.clone();
                full.extend(p);
                out.push(full);
            }
            i += (rest.len() - tail.len()) + used.max(1);
        } else {
            i += rest.chars().next().map_or(1, char::len_utf8);
        }
    }
    out
}

/// The deepest known module that `path` starts with.
fn resolve(path: &[String], modules: &BTreeSet<ModPath>) -> ModPath {
    (0..=path.len())
        .rev()
        .map(|n| path[..n].to_vec())
        .find(|p| modules.contains(p))
        .unwrap_or_default()
}

/// Strongly connected components with two or more nodes (Tarjan).
fn cycles(graph: &BTreeMap<ModPath, BTreeSet<ModPath>>) -> Vec<Vec<ModPath>> {
    struct State<'g> {
        graph: &'g BTreeMap<ModPath, BTreeSet<ModPath>>,
        index: BTreeMap<ModPath, usize>,
        low: BTreeMap<ModPath, usize>,
        stack: Vec<ModPath>,
        on_stack: BTreeSet<ModPath>,
        next: usize,
        found: Vec<Vec<ModPath>>,
    }
    fn visit(s: &mut State<'_>, v: &ModPath) {
        s.index.insert(v.clone(), s.next);
        s.low.insert(v.clone(), s.next);
        s.next += 1;
        s.stack.push(v.clone());
        s.on_stack.insert(v.clone());
        let succ: Vec<ModPath> = s.graph.get(v).into_iter().flatten().cloned().collect();
        for w in &succ {
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on_stack.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = s.stack.pop().unwrap();
                s.on_stack.remove(&w);
                let done = &w == v;
                comp.push(w);
                if done {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                s.found.push(comp);
            }
        }
    }
    let mut s = State {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        next: 0,
        found: Vec::new(),
    };
    let nodes: BTreeSet<ModPath> = graph
        .iter()
        .flat_map(|(k, v)| std::iter::once(k.clone()).chain(v.iter().cloned()))
        .collect();
    for v in &nodes {
        if !s.index.contains_key(v) {
            visit(&mut s, v);
        }
    }
    s.found
}

/// (from module, to module) -> one file that makes the edge.
type Edges = BTreeMap<(ModPath, ModPath), PathBuf>;

fn edges_of_crate(src: &Path) -> Edges {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeSet<ModPath> = files.iter().map(|f| module_of(src, f)).collect();
    let mut edges = Edges::new();
    for file in &files {
        let me = module_of(src, file);
        if is_test_file(file) || me == ["lib"] || me == ["main"] {
            continue;
        }
        let text = std::fs::read_to_string(file).unwrap();
        for path in referenced_paths(&code_only(&text), &me) {
            let target = resolve(&path, &modules);
            if target.is_empty() || me.starts_with(&target) {
                continue;
            }
            edges
                .entry((me.clone(), target))
                .or_insert_with(|| file.clone());
        }
    }
    edges
}

fn collapse(edges: &Edges, depth: usize) -> (BTreeMap<ModPath, BTreeSet<ModPath>>, Edges) {
    let mut graph: BTreeMap<ModPath, BTreeSet<ModPath>> = BTreeMap::new();
    let mut witness = Edges::new();
    for ((from, to), file) in edges {
        let (a, b) = (
            from[..from.len().min(depth)].to_vec(),
            to[..to.len().min(depth)].to_vec(),
        );
        if a.starts_with(&b) || b.starts_with(&a) {
            continue;
        }
        graph.entry(a.clone()).or_default().insert(b.clone());
        witness.entry((a, b)).or_insert_with(|| file.clone());
    }
    (graph, witness)
}

fn describe(
    cycles: &[Vec<ModPath>],
    graph: &BTreeMap<ModPath, BTreeSet<ModPath>>,
    witness: &Edges,
) -> String {
    let mut text = String::new();
    for comp in cycles {
        text.push_str(&format!(
            "cycle among {:?}:\n",
            comp.iter().map(|m| m.join("::")).collect::<Vec<_>>()
        ));
        for a in comp {
            for b in graph
                .get(a)
                .into_iter()
                .flatten()
                .filter(|b| comp.contains(b))
            {
                text.push_str(&format!(
                    "  {} -> {} (e.g. {})\n",
                    a.join("::"),
                    b.join("::"),
                    witness[&(a.clone(), b.clone())].display()
                ));
            }
        }
    }
    text
}

#[test]
fn no_module_imports_another_that_imports_it_back() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let edges = edges_of_crate(&src);
    assert!(
        edges.len() > 100,
        "the scan found only {} edges",
        edges.len()
    );
    let deepest = edges
        .keys()
        .map(|(a, b)| a.len().max(b.len()))
        .max()
        .unwrap();
    let mut report = String::new();
    for depth in 1..=deepest {
        let (graph, witness) = collapse(&edges, depth);
        let found = cycles(&graph);
        if !found.is_empty() {
            report.push_str(&format!(
                "depth {depth}:\n{}",
                describe(&found, &graph, &witness)
            ));
        }
    }
    assert!(report.is_empty(), "module import cycles in src/:\n{report}");
}

#[test]
fn the_checker_sees_use_trees_and_finds_a_planted_cycle() {
    let me: ModPath = vec!["a".into(), "b".into()];
    let code = code_only(
        "use super::{c::X, d::{e, f::G}};\n// use crate::zz::Y;\nlet s = \"crate::q\";\nlet r = r#\"crate::raw \"quoted\"\"#;\nlet c = '\\\"';\nuse crate::h::I;\n#[cfg(test)]\nmod tests { use crate::t::T; }\n",
    );
    let mut got = referenced_paths(&code, &me);
    got.sort();
    let want: Vec<ModPath> = [
        vec!["a", "c", "X"],
        vec!["a", "d", "e"],
        vec!["a", "d", "f", "G"],
        vec!["h", "I"],
    ]
    .into_iter()
    .map(|p| p.into_iter().map(String::from).collect())
    .collect();
    assert_eq!(got, want);
    let m = |s: &str| -> ModPath { s.split("::").map(String::from).collect() };
    let mut edges = Edges::new();
    edges.insert((m("x::one"), m("y")), PathBuf::from("src/x/one.rs"));
    edges.insert((m("y"), m("x::two")), PathBuf::from("src/y.rs"));
    edges.insert((m("x::two"), m("x::one")), PathBuf::from("src/x/two.rs"));
    let (graph, witness) = collapse(&edges, 1);
    let found = cycles(&graph);
    assert_eq!(found, vec![vec![m("x"), m("y")]]);
    assert!(describe(&found, &graph, &witness).contains("x -> y (e.g. src/x/one.rs)"));
    let (graph, _) = collapse(&edges, 2);
    assert_eq!(cycles(&graph).len(), 1, "x::one -> y -> x::two -> x::one");
}
