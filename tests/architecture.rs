//! Guards of the code's shape (issue "The core as a house one can live in", docs/architecture.md):
//! - no two modules of `src/` depend on each other, directly or through others (the module
//!   graph of `use` paths is acyclic; a folder's `mod.rs` only declares and re-exports);
//! - no file of `src/` is longer than `MAX_FILE_LINES` without its tests, no function longer
//!   than `MAX_FN_LINES`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A file a reviewer can hold in mind (without its `#[cfg(test)]` module).
const MAX_FILE_LINES: usize = 800;
/// A function a reviewer can read in one screen.
const MAX_FN_LINES: usize = 80;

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

/// The module path of a source file (`src/stepper/level.rs` -> `stepper::level`,
/// `src/stepper/mod.rs` -> `stepper`, `src/lib.rs` -> ``).
fn module_of(src: &Path, f: &Path) -> Vec<String> {
    let rel = f.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel.iter().map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string()).collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib" | "main")) {
        parts.pop();
    }
    parts
}

/// The code of a file without its test module, comments and string literals.
fn code_lines(text: &str) -> Vec<String> {
    let end = text.lines().position(|l| l.starts_with("#[cfg(test)]")).unwrap_or(usize::MAX);
    text.lines()
        .take(end)
        .map(|l| {
            let mut out = String::new();
            let mut in_str = false;
            let mut prev = ' ';
            let cs: Vec<char> = l.chars().collect();
            let mut i = 0;
            while i < cs.len() {
                let c = cs[i];
                if !in_str && c == '/' && cs.get(i + 1) == Some(&'/') {
                    break;
                }
                if c == '"' && prev != '\\' {
                    in_str = !in_str;
                    out.push('"');
                } else if !in_str {
                    out.push(c);
                }
                prev = c;
                i += 1;
            }
            out
        })
        .collect()
}

/// The modules a file's code refers to through `crate::a::b` and `super::a` paths (the longest
/// prefix that is a module of the crate).
fn references(me: &[String], code: &[String], modules: &BTreeSet<Vec<String>>, is_mod_rs: bool) -> BTreeSet<Vec<String>> {
    let mut out = BTreeSet::new();
    for line in code {
        let t = line.trim_start();
        // a folder's mod.rs declares and re-exports its children: not a dependency on them
        if is_mod_rs && (t.starts_with("mod ") || t.starts_with("pub mod ") || t.starts_with("pub use ")) {
            continue;
        }
        for (start, _) in line.match_indices("crate::").chain(line.match_indices("super::")) {
            if start > 0 && line.as_bytes()[start - 1].is_ascii_alphanumeric() {
                continue;
            }
            let path: String = line[start..].chars().take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':').collect();
            let segs: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
            let mut base: Vec<String> = if segs[0] == "crate" { vec![] } else { me[..me.len().saturating_sub(1)].to_vec() };
            let mut best = None;
            for s in &segs[1..] {
                base.push(s.to_string());
                if modules.contains(&base) {
                    best = Some(base.clone());
                }
            }
            // a path that names the file's own module is no dependency; one that names a
            // parent (its re-exports) is
            match best {
                Some(m) if m != me => {
                    out.insert(m);
                }
                None if segs[0] == "super" && !me.is_empty() => {
                    let parent = me[..me.len() - 1].to_vec();
                    if parent != *me {
                        out.insert(parent);
                    }
                }
                _ => {}
            }
        }
    }
    out
}

#[test]
fn no_two_modules_depend_on_each_other() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_of(&src, f)).collect();
    let mut graph: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for f in &files {
        if f.ends_with("main.rs") {
            continue; // the binary: above everything
        }
        let me = module_of(&src, f);
        let code = code_lines(&std::fs::read_to_string(f).unwrap());
        let is_mod_rs = f.ends_with("mod.rs") || f.ends_with("lib.rs");
        graph.insert(me.clone(), references(&me, &code, &modules, is_mod_rs));
    }
    assert!(graph.len() > 40, "only {} modules found", graph.len());
    assert!(graph[&vec!["stepper".to_string(), "step".to_string()]].contains(&vec!["stepper".to_string(), "level".to_string()]), "the scan finds no edges");
    // depth-first search for a cycle
    fn visit(m: &Vec<String>, g: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>, state: &mut BTreeMap<Vec<String>, u8>, stack: &mut Vec<Vec<String>>) -> Option<Vec<Vec<String>>> {
        state.insert(m.clone(), 1);
        stack.push(m.clone());
        for n in g.get(m).into_iter().flatten() {
            match state.get(n).copied().unwrap_or(0) {
                1 => {
                    let i = stack.iter().position(|s| s == n).unwrap();
                    let mut cyc = stack[i..].to_vec();
                    cyc.push(n.clone());
                    return Some(cyc);
                }
                0 => {
                    if let Some(c) = visit(n, g, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(m.clone(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for m in graph.keys() {
        if state.get(m).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(m, &graph, &mut state, &mut Vec::new()) {
                let names: Vec<String> = c.iter().map(|m| m.join("::")).collect();
                panic!("modules that depend on each other: {}", names.join(" -> "));
            }
        }
    }
}

#[test]
fn no_file_or_function_is_too_long() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut long = Vec::new();
    for f in &files {
        let code = code_lines(&std::fs::read_to_string(f).unwrap());
        let name = f.strip_prefix(&src).unwrap().display().to_string();
        if code.len() > MAX_FILE_LINES {
            long.push(format!("{name}: {} lines without its tests (at most {MAX_FILE_LINES})", code.len()));
        }
        let mut i = 0;
        while i < code.len() {
            let t = code[i].trim_start();
            let t = t.strip_prefix("pub(super) ").or_else(|| t.strip_prefix("pub(crate) ")).or_else(|| t.strip_prefix("pub ")).unwrap_or(t);
            let t = t.strip_prefix("const ").unwrap_or(t);
            let t = t.strip_prefix("unsafe ").unwrap_or(t);
            let t = t.strip_prefix("extern \"\" ").unwrap_or(t);
            if let Some(rest) = t.strip_prefix("fn ") {
                let fname: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                let (mut depth, mut seen, mut j) = (0i64, false, i);
                while j < code.len() {
                    let l = &code[j];
                    depth += l.matches('{').count() as i64 - l.matches('}').count() as i64;
                    seen |= l.contains('{');
                    if (seen && depth <= 0) || (!seen && l.trim_end().ends_with(';')) {
                        break;
                    }
                    j += 1;
                }
                if j - i + 1 > MAX_FN_LINES {
                    long.push(format!("{name}: fn {fname} is {} lines (at most {MAX_FN_LINES})", j - i + 1));
                }
            }
            i += 1;
        }
    }
    assert!(long.is_empty(), "too long:\n{}", long.join("\n"));
}
