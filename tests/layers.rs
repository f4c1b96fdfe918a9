//! The crate's layering, read from its source: every `crate::…` and `super::…` path in a file's
//! code (comments left out) is an edge to the file that defines that module. The layers of
//! src/lib.rs depend one way (a module imports only those listed above it), the learning core
//! (`agent/`) and `telemetry/` have no import circle between their files, and `telemetry/` reads
//! nothing of the trainer. docs/plans/STRUCTURE.md lists the circles still left in `train/`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The top-level modules in layer order (src/lib.rs's list); the helpers beside them are free.
const LAYERS: [&str; 10] = ["traci", "sim", "scenario", "obs", "env", "agent", "telemetry", "train", "policy", "eval"];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every .rs file under src/, as its module path (`agent::nets::gat`; `mod.rs` is its folder's).
fn modules() -> BTreeMap<Vec<String>, PathBuf> {
    fn walk(dir: &Path, prefix: &[String], out: &mut BTreeMap<Vec<String>, PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap().flatten() {
            let path = entry.path();
            let name = entry.file_name().to_string_lossy().into_owned();
            if path.is_dir() {
                walk(&path, &[prefix, &[name]].concat(), out);
            } else if let Some(stem) = name.strip_suffix(".rs") {
                let module = match stem {
                    "mod" | "lib" | "main" => prefix.to_vec(),
                    _ => [prefix, &[stem.to_string()]].concat(),
                };
                out.insert(module, path);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(&src(), &[], &mut out);
    out.remove(&Vec::new()); // lib.rs and main.rs: the roots
    out.retain(|m, _| m[0] != "cli" && m[0] != "bin");
    out
}

/// The module paths a file's code names: `crate::a::b…` and `super::…` (resolved against `module`,
/// the file's own module: a `mod.rs` is its folder's). Unit tests (from the first `#[cfg(test)]` on)
/// are left out: they are not part of the layering, and their `super` is the file itself.
fn named_paths(text: &str, module: &[String]) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    let code: String = text.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n");
    // `use a::{b, c::d}` groups name several paths: expand the braces one level deep.
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    let bytes: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < bytes.len() {
        let rest: String = bytes[i..bytes.len().min(i + 7)].iter().collect();
        let starts = (rest.starts_with("crate::") || rest.starts_with("super::"))
            && (i == 0 || !ident(bytes[i - 1]) && bytes[i - 1] != ':');
        if !starts {
            i += 1;
            continue;
        }
        let mut j = i;
        while j < bytes.len() && (ident(bytes[j]) || bytes[j] == ':') {
            j += 1;
        }
        let path: String = bytes[i..j].iter().collect();
        let mut parts: Vec<String> = path.split("::").filter(|p| !p.is_empty()).map(String::from).collect();
        // The module this file is: a `mod.rs` is its folder, so its `super` is the folder's parent.
        let mut base: Vec<String> = module.to_vec();
        if parts[0] == "crate" {
            base.clear();
            parts.remove(0);
        } else {
            while parts.first().map(String::as_str) == Some("super") {
                parts.remove(0);
                base.pop();
            }
        }
        let mut joined = base.clone();
        joined.extend(parts.iter().cloned());
        if j < bytes.len() && bytes[j] == '{' {
            let close = (j..bytes.len()).find(|&k| bytes[k] == '}').unwrap_or(j);
            let inner: String = bytes[j + 1..close].iter().collect();
            for item in inner.split(',') {
                let item: Vec<String> =
                    item.trim().split("::").map(|p| p.trim().to_string()).filter(|p| !p.is_empty()).collect();
                if let Some(first) = item.first() {
                    if first.chars().all(ident) && first != "self" {
                        out.push([joined.clone(), item].concat());
                    }
                }
            }
        }
        out.push(joined);
        i = j;
    }
    out
}

/// File-level edges: module → the modules (files) its code names, itself left out.
fn edges() -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let mods = modules();
    let mut graph = BTreeMap::new();
    for (module, path) in &mods {
        let text = std::fs::read_to_string(path).unwrap();
        let mut to = BTreeSet::new();
        for named in named_paths(&text, module) {
            // The longest prefix that is a file.
            if let Some(k) = (1..=named.len()).rev().find(|&k| mods.contains_key(&named[..k])) {
                let target = named[..k].to_vec();
                if target != *module {
                    to.insert(target);
                }
            }
        }
        graph.insert(module.clone(), to);
    }
    graph
}

/// The circles (strongly connected components of more than one file) among the files under `prefix`.
fn circles(prefix: &str) -> Vec<Vec<String>> {
    let graph = edges();
    let inside: Vec<&Vec<String>> = graph.keys().filter(|m| m[0] == prefix).collect();
    let reach = |from: &Vec<String>| {
        let mut seen = BTreeSet::new();
        let mut stack = vec![from.clone()];
        while let Some(m) = stack.pop() {
            for next in graph.get(&m).into_iter().flatten() {
                if next[0] == prefix && seen.insert(next.clone()) {
                    stack.push(next.clone());
                }
            }
        }
        seen
    };
    let reached: BTreeMap<&Vec<String>, BTreeSet<Vec<String>>> = inside.iter().map(|m| (*m, reach(m))).collect();
    let mut out: Vec<Vec<String>> = Vec::new();
    for m in &inside {
        let members: Vec<String> = inside
            .iter()
            .filter(|o| o != &m && reached[*m].contains(**o) && reached[**o].contains(*m))
            .map(|o| o.join("::"))
            .collect();
        if !members.is_empty() {
            let mut circle = [vec![m.join("::")], members].concat();
            circle.sort();
            if !out.contains(&circle) {
                out.push(circle);
            }
        }
    }
    out
}

#[test]
fn the_layers_of_lib_rs_depend_one_way() {
    let rank = |m: &str| LAYERS.iter().position(|l| *l == m);
    let mut upward = Vec::new();
    for (from, to) in edges() {
        let Some(a) = rank(&from[0]) else { continue };
        for t in to {
            if let Some(b) = rank(&t[0]) {
                if b > a {
                    upward.push(format!("{} -> {}", from.join("::"), t.join("::")));
                }
            }
        }
    }
    assert!(upward.is_empty(), "imports that run up the layers: {upward:#?}");
}

#[test]
fn agent_and_telemetry_have_no_import_circle_between_their_files() {
    for layer in ["agent", "telemetry"] {
        assert_eq!(circles(layer), Vec::<Vec<String>>::new(), "circles in {layer}/");
    }
}

#[test]
fn telemetry_reads_nothing_of_the_trainer_or_the_benchmark() {
    let graph = edges();
    let wrong: Vec<String> = graph
        .iter()
        .filter(|(m, _)| m[0] == "telemetry")
        .flat_map(|(m, to)| {
            to.iter()
                .filter(|t| ["train", "eval", "policy"].contains(&t[0].as_str()))
                .map(move |t| format!("{} -> {}", m.join("::"), t.join("::")))
        })
        .collect();
    assert!(wrong.is_empty(), "{wrong:#?}");
}

#[test]
fn the_import_reader_resolves_crate_super_and_grouped_paths() {
    let text = "use crate::agent::{batch::HostInput, nets};\nuse super::scalars; // crate::eval\n\
                let x = crate::env::ActError::new(\"a\", 1);\n#[cfg(test)]\nmod tests { use crate::train; }";
    let module: Vec<String> = ["telemetry", "curves"].map(String::from).to_vec();
    let named = named_paths(text, &module);
    let has = |p: &[&str]| named.iter().any(|n| n.iter().map(String::as_str).eq(p.iter().copied()));
    assert!(has(&["agent", "batch", "HostInput"]) && has(&["agent", "nets"]), "{named:?}");
    assert!(has(&["telemetry", "scalars"]) && has(&["env", "ActError", "new"]), "{named:?}");
    assert!(!named.iter().any(|n| n[0] == "eval"), "comments are not code: {named:?}");
    assert!(!named.iter().any(|n| n[0] == "train"), "unit tests are not the layering: {named:?}");
}
