//! The arrows inside each crate point one way: no two sibling modules (or folders of modules)
//! import each other, directly or round a longer circle. Read from the sources as text: each
//! module's `use crate::...` and `super::...` paths (and inline `crate::a::b` paths), resolved
//! to the longest module they name, lifted to the two siblings under their common parent. A
//! parent's own file (`mod.rs`, `lib.rs`) declaring and re-exporting its children is not an
//! import, and a file's `#[cfg(test)] mod` at its end is left out (tests may look anywhere).
//!
//! `cargo test --release --test cli layering:: -- --nocapture` prints each crate's module graph.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Module = Vec<String>;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file below `dir`, by its module path (`a/mod.rs` and `a.rs` are both `a`).
fn modules(dir: &Path) -> BTreeMap<Module, String> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).expect("a source folder") {
            let path = entry.expect("a folder entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let rel = path.strip_prefix(dir).expect("below the source folder");
                let mut parts: Module = rel
                    .with_extension("")
                    .iter()
                    .map(|p| p.to_string_lossy().into_owned())
                    .collect();
                if matches!(
                    parts.last().map(String::as_str),
                    Some("mod" | "lib" | "main")
                ) {
                    parts.pop();
                }
                let text = std::fs::read_to_string(&path).expect("a source file");
                out.insert(parts, text);
            }
        }
    }
    out
}

/// The source without comments and without a trailing `#[cfg(test)] mod`.
fn code(src: &str) -> String {
    let mut s: String = src
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    if let Some(i) = s.find("#[cfg(test)]\nmod ") {
        s.truncate(i);
    }
    s
}

/// The paths a `use` tree names: `a::{b, c::{d, e as f}}` gives `a::b`, `a::c::d`, `a::c::e`.
fn expand(prefix: &[String], tree: &str, out: &mut Vec<Module>) {
    let tree = tree.trim();
    if let Some(open) = tree.find('{') {
        let head: Module = tree[..open]
            .split("::")
            .map(str::trim)
            .filter(|p| !p.is_empty())
            .map(String::from)
            .collect();
        let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
        let (mut depth, mut start) = (0usize, 0usize);
        let mut parts = Vec::new();
        for (i, ch) in inner.char_indices() {
            match ch {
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
        let prefix: Module = prefix.iter().cloned().chain(head).collect();
        for p in parts.into_iter().filter(|p| !p.trim().is_empty()) {
            expand(&prefix, p, out);
        }
    } else {
        let name = tree.split(" as ").next().unwrap_or(tree);
        out.push(
            prefix
                .iter()
                .cloned()
                .chain(
                    name.split("::")
                        .map(str::trim)
                        .filter(|p| !p.is_empty())
                        .map(String::from),
                )
                .collect(),
        );
    }
}

/// The module paths (from the crate root) that module `m` refers to.
fn references(m: &[String], src: &str) -> Vec<Module> {
    // `super` is the parent module, for `a/b.rs` and `a/b/mod.rs` alike.
    let parent: Module = m[..m.len().saturating_sub(1)].to_vec();
    let s = code(src);
    let mut out = Vec::new();
    let mut rest = s.as_str();
    while let Some(i) = rest.find("use ") {
        let after = &rest[i + 4..];
        let end = after.find(';').unwrap_or(after.len());
        let tree = after[..end].trim();
        if let Some(t) = tree.strip_prefix("crate::") {
            expand(&[], t, &mut out);
        } else if let Some(t) = tree.strip_prefix("super::") {
            expand(&parent, t, &mut out);
        }
        rest = &after[end..];
    }
    for (word, base) in [("crate::", Vec::new()), ("super::", parent.clone())] {
        let mut rest = s.as_str();
        while let Some(i) = rest.find(word) {
            let before = rest[..i].chars().last();
            let after = &rest[i + word.len()..];
            let len = after
                .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                .unwrap_or(after.len());
            if !before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                let path = after[..len].trim_end_matches(':');
                out.push(
                    base.iter()
                        .cloned()
                        .chain(path.split("::").map(String::from))
                        .collect(),
                );
            }
            rest = &after[len..];
        }
    }
    out
}

/// The sibling graph: an edge a -> b between two children of one parent when anything below a
/// refers to anything below b.
fn graph(dir: &Path) -> BTreeMap<Module, BTreeSet<Module>> {
    let mods = modules(dir);
    let mut g: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    for (m, src) in &mods {
        for r in references(m, src) {
            let Some(target) = (1..=r.len())
                .rev()
                .map(|k| r[..k].to_vec())
                .find(|p| mods.contains_key(p))
            else {
                continue;
            };
            let common = m.iter().zip(&target).take_while(|(a, b)| a == b).count();
            if common == m.len() || common == target.len() {
                continue; // an ancestor's or a descendant's: not between siblings
            }
            g.entry(m[..=common].to_vec())
                .or_default()
                .insert(target[..=common].to_vec());
        }
    }
    g
}

/// The circles of `g` (strongly connected components of more than one module), Tarjan's.
fn circles(g: &BTreeMap<Module, BTreeSet<Module>>) -> Vec<Vec<Module>> {
    struct Tarjan<'a> {
        g: &'a BTreeMap<Module, BTreeSet<Module>>,
        index: BTreeMap<Module, usize>,
        low: BTreeMap<Module, usize>,
        stack: Vec<Module>,
        out: Vec<Vec<Module>>,
    }
    impl Tarjan<'_> {
        fn visit(&mut self, v: &Module) {
            let i = self.index.len();
            self.index.insert(v.clone(), i);
            self.low.insert(v.clone(), i);
            self.stack.push(v.clone());
            for w in self.g.get(v).into_iter().flatten() {
                if !self.index.contains_key(w) {
                    self.visit(w);
                    let lw = self.low[w];
                    let lv = self.low.get_mut(v).expect("visited");
                    *lv = (*lv).min(lw);
                } else if self.stack.contains(w) {
                    let iw = self.index[w];
                    let lv = self.low.get_mut(v).expect("visited");
                    *lv = (*lv).min(iw);
                }
            }
            if self.low[v] == self.index[v] {
                let at = self
                    .stack
                    .iter()
                    .rposition(|x| x == v)
                    .expect("on the stack");
                let comp = self.stack.split_off(at);
                if comp.len() > 1 {
                    self.out.push(comp);
                }
            }
        }
    }
    let mut t = Tarjan {
        g,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        out: Vec::new(),
    };
    let nodes: BTreeSet<Module> = g.keys().chain(g.values().flatten()).cloned().collect();
    for v in &nodes {
        if !t.index.contains_key(v) {
            t.visit(v);
        }
    }
    t.out
}

fn source_dirs() -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = ["model", "inverse", "report", "service"]
        .iter()
        .map(|c| root().join("crates").join(c).join("src"))
        .collect();
    dirs.push(root().join("crates/cli"));
    dirs
}

#[test]
fn no_two_modules_of_a_crate_import_each_other() {
    let mut found = Vec::new();
    for dir in source_dirs() {
        let g = graph(&dir);
        for (a, bs) in &g {
            println!(
                "{}: {} -> {:?}",
                dir.display(),
                a.join("::"),
                bs.iter().map(|b| b.join("::")).collect::<Vec<_>>()
            );
        }
        for c in circles(&g) {
            let names: Vec<String> = c.iter().map(|m| m.join("::")).collect();
            found.push(format!("{}: {}", dir.display(), names.join(" <-> ")));
        }
    }
    assert!(
        found.is_empty(),
        "modules that import each other:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_check_sees_a_circle_and_its_absence() {
    let g = |edges: &[(&str, &str)]| {
        let mut g: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
        for (a, b) in edges {
            g.entry(vec![a.to_string()])
                .or_default()
                .insert(vec![b.to_string()]);
        }
        g
    };
    assert_eq!(circles(&g(&[("a", "b"), ("b", "c"), ("c", "a")])).len(), 1);
    assert!(circles(&g(&[("a", "b"), ("b", "c"), ("a", "c")])).is_empty());
    let mut refs = Vec::new();
    expand(&[], "a::{b, c::{d, e as f}}", &mut refs);
    assert_eq!(
        refs,
        vec![vec!["a", "b"], vec!["a", "c", "d"], vec!["a", "c", "e"]]
    );
    let from_leaf = references(
        &["x".into(), "y".into()],
        "use super::z::W;\nfn f() { crate::q::r(); }",
    );
    assert_eq!(
        from_leaf,
        vec![vec!["x", "z", "W"], vec!["q", "r"], vec!["x", "z", "W"]]
    );
}

/// Functions longer than this need a reason: a line `/// Long: why` in their doc comment.
const MAX_FN_LINES: usize = 120;
/// Source files longer than this are split (unit tests go to a `tests.rs` beside the module).
const MAX_FILE_LINES: usize = 1000;

/// The functions of `src` over [`MAX_FN_LINES`] lines without a `Long:` reason: (line, name, length).
fn long_functions(src: &str) -> Vec<(usize, String, usize)> {
    let lines: Vec<&str> = src.lines().collect();
    let mut out = Vec::new();
    for (k, l) in lines.iter().enumerate() {
        let t = l.trim_start();
        let t = t
            .strip_prefix("pub(crate) ")
            .or_else(|| t.strip_prefix("pub(super) "))
            .unwrap_or(t);
        let t = t.strip_prefix("pub ").unwrap_or(t);
        let t = t.strip_prefix("const ").unwrap_or(t);
        let t = t.strip_prefix("async ").unwrap_or(t);
        let Some(rest) = t.strip_prefix("fn ") else {
            continue;
        };
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        let (mut depth, mut started, mut end) = (0i64, false, None);
        for (j, line) in lines.iter().enumerate().skip(k) {
            let code = strip_literals(line);
            for ch in code.chars() {
                match ch {
                    '{' => {
                        depth += 1;
                        started = true;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
            if started && depth <= 0 {
                end = Some(j);
                break;
            }
            if !started && code.trim_end().ends_with(';') {
                break;
            }
        }
        let Some(end) = end else { continue };
        let len = end - k + 1;
        let reason = lines[..k]
            .iter()
            .rev()
            .take_while(|l| l.trim_start().starts_with("///") || l.trim_start().starts_with("#["))
            .any(|l| l.trim_start().starts_with("/// Long:"));
        if len > MAX_FN_LINES && !reason {
            out.push((k + 1, name, len));
        }
    }
    out
}

/// A line without its comment, string and character literals (so their braces do not count).
fn strip_literals(line: &str) -> String {
    let mut out = String::new();
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' => {
                while let Some(d) = chars.next() {
                    match d {
                        '\\' => {
                            chars.next();
                        }
                        '"' => break,
                        _ => {}
                    }
                }
            }
            '\'' => {
                // A character literal ('{', '\n'); a lifetime ('a) has no closing quote soon.
                let ahead: Vec<char> = chars.clone().take(3).collect();
                match ahead.as_slice() {
                    ['\\', _, '\'', ..] => {
                        chars.nth(2);
                    }
                    [_, '\'', ..] => {
                        chars.nth(1);
                    }
                    _ => {}
                }
            }
            '/' if chars.peek() == Some(&'/') => break,
            _ => out.push(c),
        }
    }
    out
}

#[test]
fn no_file_over_a_thousand_lines_and_no_long_function_without_its_reason() {
    let mut found = Vec::new();
    for dir in source_dirs() {
        let mut stack = vec![dir];
        while let Some(d) = stack.pop() {
            for entry in std::fs::read_dir(&d).expect("a source folder") {
                let path = entry.expect("a folder entry").path();
                if path.is_dir() {
                    stack.push(path);
                } else if path.extension().is_some_and(|e| e == "rs") {
                    let src = std::fs::read_to_string(&path).expect("a source file");
                    let n = src.lines().count();
                    if n > MAX_FILE_LINES {
                        found.push(format!("{}: {n} lines", path.display()));
                    }
                    for (line, name, len) in long_functions(&src) {
                        found.push(format!(
                            "{}:{line}: fn {name} is {len} lines",
                            path.display()
                        ));
                    }
                }
            }
        }
    }
    found.sort();
    assert!(
        found.is_empty(),
        "over the limits (a reason: `/// Long: why`):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_length_check_counts_braces_outside_literals() {
    let body: String = (0..130)
        .map(|_| "    let c = '{'; let s = \"}}\";\n")
        .collect();
    let src = format!("fn long() {{\n{body}}}\n\n/// Long: a table.\nfn excused() {{\n{body}}}\n");
    assert_eq!(long_functions(&src), vec![(1, "long".to_string(), 132)]);
}
