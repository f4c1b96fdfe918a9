//! Helpers of the tests that run `dqgat train` as a child process (tests/train_live.rs,
//! tests/train_config_live.rs): the binary, the smoke config with edits, a child's output as text.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// `dqgat`, run from the checkout (configs/ and sumo-nets/ resolve there).
pub fn dqgat() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_dqgat"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

pub fn smoke_config() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml")).unwrap()
}

/// The smoke config with `key = value` lines replaced or added in `[section]`, written to
/// `dir/config.toml`.
pub fn config_with(dir: &Path, edits: &[(&str, &str, &str)]) -> PathBuf {
    let mut text = smoke_config();
    for (section, key, value) in edits {
        let header = format!("[{section}]\n");
        let start = text.find(&header).expect("section in smoke.toml") + header.len();
        let end = text[start..].find("\n[").map_or(text.len(), |i| start + i);
        let body: String = text[start..end]
            .lines()
            .filter(|l| !l.starts_with(&format!("{key} ")) && !l.starts_with(&format!("{key}=")))
            .map(|l| format!("{l}\n"))
            .collect();
        text = format!("{}{key} = {value}\n{body}{}", &text[..start], &text[end..]);
    }
    let path = dir.join("config.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// stdout then stderr.
pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

pub fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("dqgat runs")
}
