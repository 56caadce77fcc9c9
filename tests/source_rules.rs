//! Rules the compiler does not check, read from the source: no import circle between the module files of any crate, no non-test function over 100 lines, and a core that names no I/O, clock, thread or printing.
//!
//! The reader is a small lexer (comments, strings and char literals blanked,
//! `#[cfg(test)]` items cut) — enough for these rules, not a Rust parser.
//! An import edge is a path as written (`use crate::a::B`, `super::x::f()`,
//! `child::g()`) to the module file it names; `pub use` re-exports are naming,
//! not dependencies, and `mod x;` declarations are not edges.
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The crates' source roots (every workspace crate and the root package).
fn source_roots() -> Vec<PathBuf> {
    let mut roots = vec![root().join("src"), root().join("sim/src")];
    let mut crates: Vec<PathBuf> = std::fs::read_dir(root().join("crates")).expect("crates/").map(|e| e.expect("entry").path().join("src")).filter(|p| p.is_dir()).collect();
    crates.sort();
    roots.extend(crates);
    roots
}

/// Source with comments, string and char literals replaced by spaces (newlines kept, so line numbers hold).
fn blank_literals(src: &str) -> String {
    let b: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == '/' && b.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if b[i] == '*' && b.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
        } else if (c == 'r' || (c == 'b' && next == Some('r'))) && is_raw_string_start(&b, i) && !ident_char_before(&b, i) {
            // r"…", r#"…"#, br#"…"#
            let mut j = i + if c == 'b' { 2 } else { 1 };
            let mut hashes = 0;
            while b[j] == '#' {
                hashes += 1;
                j += 1;
            }
            j += 1; // the opening quote
            for _ in i..j {
                out.push(' ');
            }
            i = j;
            while i < b.len() {
                if b[i] == '"' && (0..hashes).all(|k| b.get(i + 1 + k) == Some(&'#')) {
                    for _ in 0..=hashes {
                        out.push(' ');
                    }
                    i += 1 + hashes;
                    break;
                }
                out.push(blank(b[i]));
                i += 1;
            }
        } else if c == '"' {
            out.push(' ');
            i += 1;
            while i < b.len() && b[i] != '"' {
                if b[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < b.len() {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c == '\'' {
            // A char literal ('x', '\n', '\u{..}') or a lifetime / label ('a).
            let lit_len = if next == Some('\\') {
                b.get(i + 3..).and_then(|r| r.iter().position(|&ch| ch == '\'')).map(|p| p + 4)
            } else if b.get(i + 2) == Some(&'\'') {
                Some(3)
            } else {
                None
            };
            match lit_len {
                Some(n) => {
                    for _ in 0..n {
                        out.push(' ');
                    }
                    i += n;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn ident_char_before(b: &[char], i: usize) -> bool {
    i > 0 && (b[i - 1].is_alphanumeric() || b[i - 1] == '_')
}

fn is_raw_string_start(b: &[char], i: usize) -> bool {
    let mut j = i + if b[i] == 'b' { 2 } else { 1 };
    while j < b.len() && b[j] == '#' {
        j += 1;
    }
    j < b.len() && b[j] == '"'
}

/// The index just past the item that starts at `from`: its balanced `{…}` block, or its `;`.
fn item_end(s: &[u8], from: usize) -> usize {
    let mut i = from;
    let mut paren = 0i32;
    while i < s.len() {
        match s[i] {
            b'(' | b'[' => paren += 1,
            b')' | b']' => paren -= 1,
            b';' if paren <= 0 => return i + 1,
            b'{' if paren <= 0 => return block_end(s, i),
            _ => {}
        }
        i += 1;
    }
    s.len()
}

/// The index just past the `}` matching the `{` at `open`.
fn block_end(s: &[u8], open: usize) -> usize {
    let mut depth = 0i32;
    for (k, &c) in s.iter().enumerate().skip(open) {
        if c == b'{' {
            depth += 1;
        } else if c == b'}' {
            depth -= 1;
            if depth == 0 {
                return k + 1;
            }
        }
    }
    s.len()
}

/// Literals blanked and every `#[cfg(test)]` item (module, function, impl) blanked too.
/// Returns the code and the names of file modules declared as `#[cfg(test)] mod name;`.
fn code_without_tests(src: &str) -> (String, Vec<String>) {
    let mut s = blank_literals(src).into_bytes();
    let mut test_files = Vec::new();
    let pat = b"#[cfg(test)]";
    let mut i = 0;
    while let Some(p) = find(&s, pat, i) {
        let end = item_end(&s, p + pat.len());
        let item = String::from_utf8_lossy(&s[p + pat.len()..end]).to_string();
        let words: Vec<&str> = item.split(|c: char| !(c.is_alphanumeric() || c == '_')).filter(|w| !w.is_empty()).collect();
        if item.trim_end().ends_with(';') && words.contains(&"mod") {
            if let Some(name) = words.iter().skip_while(|w| **w != "mod").nth(1) {
                test_files.push(name.to_string());
            }
        }
        for c in &mut s[p..end] {
            if *c != b'\n' {
                *c = b' ';
            }
        }
        i = end;
    }
    (String::from_utf8(s).expect("ascii blanking keeps utf-8"), test_files)
}

fn find(hay: &[u8], needle: &[u8], from: usize) -> Option<usize> {
    hay.get(from..)?.windows(needle.len()).position(|w| w == needle).map(|p| p + from)
}

/// One crate's module files: module path (`["link", "task"]`) → non-test code.
fn crate_modules(src_root: &Path) -> BTreeMap<Vec<String>, (PathBuf, String)> {
    let mut files = Vec::new();
    collect_rs(src_root, &mut files);
    let mut raw = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(src_root).expect("under root").with_extension("");
        let mut path: Vec<String> = rel.iter().map(|c| c.to_string_lossy().to_string()).collect();
        if matches!(path.last().map(String::as_str), Some("mod" | "lib" | "main")) {
            path.pop();
        }
        if path.first().is_some_and(|p| p == "bin") {
            continue; // src/bin/* are crates of their own
        }
        let src = std::fs::read_to_string(&f).expect("read source");
        raw.insert(path, (f, code_without_tests(&src)));
    }
    // Files that are `#[cfg(test)] mod x;` of their parent are tests, not code.
    let test_mods: BTreeSet<Vec<String>> = raw
        .iter()
        .flat_map(|(m, (_, (_, tests)))| {
            tests.iter().map(move |t| {
                let mut c = m.clone();
                c.push(t.clone());
                c
            })
        })
        .collect();
    raw.into_iter()
        .filter(|(m, _)| !test_mods.iter().any(|t| m.starts_with(t)))
        .map(|(m, (f, (code, _)))| (m, (f, code)))
        .collect()
}

fn collect_rs(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read dir") {
        let p = e.expect("entry").path();
        if p.is_dir() {
            collect_rs(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The path expressions of a module's code: `use` trees expanded (re-exports left out) and `a::b` paths.
fn paths_in(code: &str) -> Vec<Vec<String>> {
    let mut paths = Vec::new();
    let mut rest = code.to_string();
    // `use` statements: expand their trees; `pub … use` are re-exports, not edges.
    let bytes = code.as_bytes();
    let mut i = 0;
    while let Some(p) = find(bytes, b"use ", i) {
        let word_start = p == 0 || !(bytes[p - 1].is_ascii_alphanumeric() || bytes[p - 1] == b'_');
        let Some(semi) = find(bytes, b";", p) else { break };
        if word_start {
            let before = code[..p].trim_end();
            let is_reexport = before.ends_with("pub") || (before.ends_with(')') && before[..before.rfind('(').unwrap_or(0)].trim_end().ends_with("pub"));
            if !is_reexport {
                // `A as B` keeps its `A`: mark the rename before the spaces go.
                let spaced = code[p + 4..semi].split_whitespace().collect::<Vec<_>>().join(" ").replace(" as ", "#");
                let tree: String = spaced.chars().filter(|c| !c.is_whitespace()).collect();
                expand_use("", &tree, &mut paths);
            }
            rest.replace_range(p..semi, &" ".repeat(semi - p));
        }
        i = semi + 1;
    }
    // Other paths: identifier segments joined by `::`.
    let b = rest.as_bytes();
    let mut k = 0;
    while k < b.len() {
        if (b[k].is_ascii_alphabetic() || b[k] == b'_') && (k == 0 || !(b[k - 1].is_ascii_alphanumeric() || b[k - 1] == b'_' || b[k - 1] == b':')) {
            let mut segs = Vec::new();
            let mut j = k;
            loop {
                let s0 = j;
                while j < b.len() && (b[j].is_ascii_alphanumeric() || b[j] == b'_') {
                    j += 1;
                }
                segs.push(rest[s0..j].to_string());
                if b.get(j) == Some(&b':') && b.get(j + 1) == Some(&b':') && b.get(j + 2).is_some_and(|c| c.is_ascii_alphabetic() || *c == b'_') {
                    j += 2;
                } else {
                    break;
                }
            }
            if segs.len() > 1 {
                paths.push(segs);
            }
            k = j;
        } else {
            k += 1;
        }
    }
    paths
}

fn expand_use(prefix: &str, tree: &str, out: &mut Vec<Vec<String>>) {
    let mut depth = 0;
    let mut start = 0;
    let mut parts = Vec::new();
    for (i, c) in tree.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&tree[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&tree[start..]);
    for part in parts.into_iter().filter(|p| !p.is_empty()) {
        if let Some(open) = part.find('{') {
            let inner = &part[open + 1..part.rfind('}').unwrap_or(part.len())];
            expand_use(&format!("{prefix}{}", &part[..open]), inner, out);
        } else {
            let full = format!("{prefix}{part}");
            let full = full.split('#').next().unwrap_or(&full).trim_end_matches("::");
            let segs: Vec<String> = full.split("::").filter(|s| !s.is_empty()).map(str::to_string).collect();
            if !segs.is_empty() {
                out.push(segs);
            }
        }
    }
}

/// The module file a path as written names, seen from module `m`; `None` for other crates' paths.
fn target(m: &[String], path: &[String], mods: &BTreeMap<Vec<String>, (PathBuf, String)>) -> Option<Vec<String>> {
    let mut base: Vec<String>;
    let mut segs = path;
    match segs[0].as_str() {
        "crate" => {
            base = Vec::new();
            segs = &segs[1..];
        }
        "self" | "super" => {
            base = m.to_vec();
            while let Some(first) = segs.first() {
                match first.as_str() {
                    "super" => {
                        base.pop();
                    }
                    "self" => {}
                    _ => break,
                }
                segs = &segs[1..];
            }
        }
        child => {
            let mut c = m.to_vec();
            c.push(child.to_string());
            if !mods.contains_key(&c) {
                return None;
            }
            base = m.to_vec();
        }
    }
    base.extend(segs.iter().cloned());
    (0..=base.len()).rev().map(|k| base[..k].to_vec()).find(|p| mods.contains_key(p))
}

/// Strongly connected components with more than one module (Tarjan, iterative over a small graph).
fn circles(graph: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<Vec<Vec<String>>> {
    // Reachability closure is plenty for a few hundred modules.
    let nodes: Vec<&Vec<String>> = graph.keys().collect();
    let reach = |from: &Vec<String>| {
        let mut seen = BTreeSet::new();
        let mut stack = vec![from.clone()];
        while let Some(n) = stack.pop() {
            for t in graph.get(&n).into_iter().flatten() {
                if seen.insert(t.clone()) {
                    stack.push(t.clone());
                }
            }
        }
        seen
    };
    let reaches: BTreeMap<&Vec<String>, BTreeSet<Vec<String>>> = nodes.iter().map(|n| (*n, reach(n))).collect();
    let mut done = BTreeSet::new();
    let mut out = Vec::new();
    for n in &nodes {
        if done.contains(*n) || !reaches[n].contains(*n) {
            continue;
        }
        let comp: Vec<Vec<String>> = nodes.iter().filter(|o| reaches[n].contains(**o) && reaches[*o].contains(*n)).map(|o| (*o).clone()).collect();
        done.extend(comp.iter().cloned());
        out.push(comp);
    }
    out
}

fn import_graph(src_root: &Path) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let mods = crate_modules(src_root);
    let mut g = BTreeMap::new();
    for (m, (_, code)) in &mods {
        let edges: BTreeSet<Vec<String>> = paths_in(code).iter().filter_map(|p| target(m, p, &mods)).filter(|t| t != m).collect();
        g.insert(m.clone(), edges);
    }
    g
}

fn show(m: &[String]) -> String {
    if m.is_empty() {
        "crate root".into()
    } else {
        m.join("::")
    }
}

#[test]
fn no_crate_has_an_import_circle() {
    let mut found = Vec::new();
    for src in source_roots() {
        let g = import_graph(&src);
        assert!(!g.is_empty(), "no modules under {}", src.display());
        for c in circles(&g) {
            found.push(format!("{}: {}", src.strip_prefix(root()).unwrap_or(&src).display(), c.iter().map(|m| show(m)).collect::<Vec<_>>().join(", ")));
        }
    }
    assert!(found.is_empty(), "import circles (modules that reach each other through their imports):\n{}", found.join("\n"));
}

/// The reader finds a circle where there is one (a guard against a checker that passes everything).
#[test]
fn the_circle_finder_sees_a_planted_circle() {
    let dir = std::env::temp_dir().join(format!("uavbeam-circle-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("a")).expect("mkdir");
    std::fs::write(dir.join("lib.rs"), "//! x\npub mod a;\npub mod b;\n// use crate::c;\n").expect("write");
    std::fs::write(dir.join("a/mod.rs"), "//! a\npub mod inner;\npub use inner::X;\nfn f() { let s = \"crate::b::Q\"; }\n").expect("write");
    std::fs::write(dir.join("a/inner.rs"), "//! inner\nuse crate::b::{Y, other::{Z as W}};\npub struct X;\n").expect("write");
    std::fs::write(dir.join("b.rs"), "//! b\npub struct Y;\nfn g() -> crate::a::inner::X { crate::a::inner::X }\n#[cfg(test)]\nmod tests { use crate::a::X; }\n").expect("write");
    let g = import_graph(&dir);
    let c = circles(&g);
    std::fs::remove_dir_all(&dir).ok();
    let names: Vec<Vec<String>> = c.iter().map(|comp| comp.iter().map(|m| show(m)).collect()).collect();
    assert_eq!(names, vec![vec!["a::inner".to_string(), "b".to_string()]], "graph: {g:?}");
}

/// Every non-test function's length in lines, `fn` line to closing brace.
fn function_lengths(path: &Path) -> Vec<(String, usize, usize)> {
    let src = std::fs::read_to_string(path).expect("read source");
    let (code, _) = code_without_tests(&src);
    let b = code.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while let Some(p) = find(b, b"fn ", i) {
        i = p + 3;
        if p > 0 && (b[p - 1].is_ascii_alphanumeric() || b[p - 1] == b'_') {
            continue;
        }
        let name: String = code[p + 3..].trim_start().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        if name.is_empty() {
            continue; // `fn(` types
        }
        // The body: the first `{` outside parentheses, unless a `;` ends a declaration first.
        let mut k = p + 3;
        let mut paren = 0i32;
        let body = loop {
            match b.get(k) {
                None => break None,
                Some(b'(' | b'[') => paren += 1,
                Some(b')' | b']') => paren -= 1,
                Some(b';') if paren <= 0 => break None,
                Some(b'{') if paren <= 0 => break Some(k),
                _ => {}
            }
            k += 1;
        };
        if let Some(open) = body {
            let end = block_end(b, open);
            let first = code[..p].matches('\n').count() + 1;
            let last = code[..end].matches('\n').count() + 1;
            out.push((name, first, last - first + 1));
        }
    }
    out
}

#[test]
fn no_function_outside_tests_is_over_100_lines() {
    const MAX: usize = 100;
    let mut long = Vec::new();
    for src in source_roots() {
        let mut files = Vec::new();
        collect_rs(&src, &mut files);
        for (_, (f, _)) in crate_modules(&src) {
            for (name, line, n) in function_lengths(&f) {
                if n > MAX {
                    long.push(format!("{}:{line} fn {name}: {n} lines", f.strip_prefix(root()).unwrap_or(&f).display()));
                }
            }
        }
    }
    assert!(long.is_empty(), "functions over {MAX} lines (split them along their stages):\n{}", long.join("\n"));
}

#[test]
fn function_lengths_are_measured_from_fn_to_its_closing_brace() {
    let dir = std::env::temp_dir().join(format!("uavbeam-fnlen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("mkdir");
    let f = dir.join("x.rs");
    std::fs::write(&f, "trait T { fn decl(&self) -> u8; }\nfn a() -> Result<(), ()> {\n    let s = \"}\";\n    let c = '}';\n    Ok(())\n}\n#[cfg(test)]\nmod tests {\n    fn hidden() {}\n}\n").expect("write");
    let got = function_lengths(&f);
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(got, vec![("a".to_string(), 2, 5)]);
}

/// What the core's code may not name: I/O, clocks, threads, processes, the environment, printing.
const FORBIDDEN_IN_CORE_SOURCE: [&str; 13] = ["std::time", "std::fs", "std::net", "std::thread", "std::io", "std::process", "std::env", "println!", "eprintln!", "print!", "eprint!", "dbg!", "Instant"];

#[test]
fn the_core_source_names_no_io_clock_thread_or_printing() {
    let core = root().join("crates/core/src");
    let mut found = Vec::new();
    for (_, (f, code)) in crate_modules(&core) {
        for (n, line) in code.lines().enumerate() {
            let squeezed: String = line.chars().filter(|c| !c.is_whitespace()).collect();
            for bad in FORBIDDEN_IN_CORE_SOURCE {
                // `use std::{fs, …}` is caught by its expanded form below.
                let hit = if bad.ends_with('!') { squeezed.contains(bad) && !squeezed.contains(&format!("_{bad}")) } else { contains_word(&squeezed, bad) };
                if hit {
                    found.push(format!("{}:{}: {bad}", f.strip_prefix(root()).unwrap_or(&f).display(), n + 1));
                }
            }
        }
        for p in paths_in(&code) {
            if p.len() >= 2 && p[0] == "std" && ["time", "fs", "net", "thread", "io", "process", "env"].contains(&p[1].as_str()) {
                found.push(format!("{}: std::{}", f.strip_prefix(root()).unwrap_or(&f).display(), p[1]));
            }
        }
    }
    found.sort();
    found.dedup();
    assert!(found.is_empty(), "the core must stay pure (time passed in, results returned, no I/O):\n{}", found.join("\n"));
}

fn contains_word(hay: &str, word: &str) -> bool {
    hay.match_indices(word).any(|(i, _)| {
        let before = hay[..i].chars().next_back();
        let after = hay[i + word.len()..].chars().next();
        !before.is_some_and(|c| c.is_alphanumeric() || c == '_') && !after.is_some_and(|c| c.is_alphanumeric() || c == '_')
    })
}

#[test]
fn the_core_guard_sees_a_use_group() {
    let (code, _) = code_without_tests("use std::{fs, collections::HashMap};\n// std::fs in a comment\nfn f() { let s = \"std::net\"; }\n");
    let hits: Vec<Vec<String>> = paths_in(&code).into_iter().filter(|p| p[0] == "std").collect();
    assert_eq!(hits, vec![vec!["std".to_string(), "fs".to_string()], vec!["std".into(), "collections".into(), "HashMap".into()]]);
}
