//! dqgat mirrors TraCI's constants once, from SUMO 1.15 (`src/traci/constants.rs`). These tests
//! check the mirror against the two SUMOs the suite runs (Debian's 1.15, and 1.28 that .ci/setup
//! puts in .deps/), through each one's Python `traci/constants.py`, and pin what 1.28 changed: a
//! new change fails here and has to be looked at.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The constants of SUMO's Python mirror, as Python evaluates them (some are expressions such as
/// `1 << 16`), values normalised by [`number`].
fn python_constants(path: &Path) -> BTreeMap<String, String> {
    assert!(path.is_file(), "{} is missing (run .ci/setup)", path.display());
    let dump = "import runpy, sys\n\
                for k, v in sorted(runpy.run_path(sys.argv[1]).items()):\n\
                \x20   if k.isupper() and isinstance(v, (int, float)): print(k, v)";
    let out = std::process::Command::new("/usr/bin/python3").args(["-c", dump]).arg(path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter_map(|l| l.split_once(' ').map(|(k, v)| (k.to_string(), number(v))))
        .collect()
}

/// `pub const NAME: T = value;` lines of our mirror.
fn our_constants() -> BTreeMap<String, String> {
    include_str!("../src/traci/constants.rs")
        .lines()
        .filter_map(|l| {
            let rest = l.strip_prefix("pub const ")?;
            let (name, rest) = rest.split_once(':')?;
            let value = rest.split_once(" = ")?.1.trim_end_matches(';');
            Some((name.to_string(), number(value)))
        })
        .collect()
}

/// `0x2e`, `-0x04`, `46` and `46.0` all read `46`; anything else as written.
fn number(v: &str) -> String {
    let v = v.trim();
    let (neg, digits) = v.strip_prefix('-').map_or((false, v), |d| (true, d));
    let parsed = match digits.strip_prefix("0x") {
        Some(hex) => i64::from_str_radix(hex, 16).ok().map(|n| n as f64),
        None => digits.parse::<f64>().ok(),
    };
    match parsed {
        Some(n) => format!("{}", if neg { -n } else { n }),
        None => v.to_string(),
    }
}

fn sumo_1_28_constants() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".deps/eclipse-sumo-1.28.0/sumo/tools/traci/constants.py")
}

#[test]
fn our_mirror_is_sumo_1_15s_constants() {
    let ours = our_constants();
    let debian = python_constants(Path::new("/usr/share/sumo/tools/traci/constants.py"));
    assert!(ours.len() > 500, "{} constants parsed", ours.len());
    assert_eq!(ours, debian);
}

/// SUMO 1.28 added 47 constants and changed three of 1.15's: the API level (20 → 22), a traffic
/// light type's code (NEMA took 0x04) and `TL_EXTERNAL_STATE`, removed. dqgat sends none but the
/// version, which it checks against `SUPPORTED_API`.
#[test]
fn sumo_1_28_changes_no_constant_dqgat_sends() {
    let ours = our_constants();
    let newest = python_constants(&sumo_1_28_constants());
    let changed: Vec<&str> =
        ours.iter().filter(|(name, value)| newest.get(*name) != Some(value)).map(|(n, _)| n.as_str()).collect();
    assert_eq!(changed, ["TL_EXTERNAL_STATE", "TRACI_VERSION", "TRAFFICLIGHT_TYPE_DELAYBASED"]);
    assert_eq!(newest["TRACI_VERSION"], "22");
    assert!(dqgat::traci::install::SUPPORTED_API.contains(&22));
    let mut sources = Vec::new();
    collect_rs(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src"), &mut sources);
    for file in sources.iter().filter(|f| !f.ends_with("traci/constants.rs")) {
        let text = std::fs::read_to_string(file).unwrap();
        for name in changed.iter().filter(|n| **n != "TRACI_VERSION") {
            assert!(!text.contains(name), "{} uses {name}, which SUMO 1.28 changed", file.display());
        }
    }
}

fn collect_rs(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        if path.is_dir() {
            collect_rs(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn numbers_are_compared_by_value() {
    assert_eq!(number("0x2e"), "46");
    assert_eq!(number("46"), "46");
    assert_eq!(number("-0x04"), "-4");
    assert_eq!(number("-1073741824.0"), "-1073741824");
    assert_eq!(number("'x'"), "'x'");
}
