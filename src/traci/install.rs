//! Which SUMO dqgat runs. `$SUMO_HOME` takes precedence over `PATH` for `sumo`, `netconvert` and
//! libsumo, as SUMO's own `sumolib.checkBinary` does: a user with PyPI's eclipse-sumo or a build
//! of their own points SUMO_HOME at it and gets it everywhere, child processes included.
//!
//! Tested: Debian 12's SUMO 1.15 (TraCI API 20) and eclipse-sumo 1.28 from PyPI (API 22); see
//! docs/SIMULATION.md for what differs between them.

use super::error::TraciError;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

/// Where to find the SUMO binaries, as one line for the user.
pub const INSTALL_HINT: &str = "install SUMO with `sudo apt-get install sumo sumo-tools` (or run .ci/setup), \
     or set SUMO_HOME to a SUMO installation";

/// The TraCI API levels dqgat supports without a warning: 20 (SUMO 1.15) to 22 (SUMO 1.20–1.28).
pub const SUPPORTED_API: std::ops::RangeInclusive<i32> = 20..=22;

/// Locates a SUMO tool (`sumo`, `netconvert`, ...): `$SUMO_HOME/bin` first, then `PATH`. A
/// SUMO_HOME without the tool is warned about (once per tool), never silently passed over.
pub fn find_sumo_tool(name: &str) -> Result<PathBuf, TraciError> {
    let home = std::env::var_os("SUMO_HOME").map(PathBuf::from);
    let path: Vec<PathBuf> = std::env::var_os("PATH").map(|p| std::env::split_paths(&p).collect()).unwrap_or_default();
    let (found, warning) = pick_sumo_tool(name, home.as_deref(), &path);
    if let Some(w) = warning {
        static WARNED: Mutex<Vec<String>> = Mutex::new(Vec::new());
        let mut warned = WARNED.lock().unwrap_or_else(|e| e.into_inner());
        if !warned.iter().any(|n| n == name) {
            warned.push(name.to_string());
            tracing::warn!("{w}");
        }
    }
    found.ok_or_else(|| {
        let home = home.map(|h| format!(" (SUMO_HOME={})", h.display())).unwrap_or_default();
        TraciError::Start(format!("`{name}` not found on PATH or in $SUMO_HOME/bin{home}: {INSTALL_HINT}"))
    })
}

/// [`find_sumo_tool`]'s choice among `home/bin` and the `path` folders, and the warning a
/// `home` without the tool deserves.
fn pick_sumo_tool(name: &str, home: Option<&Path>, path: &[PathBuf]) -> (Option<PathBuf>, Option<String>) {
    let in_home = home.map(|h| h.join("bin").join(name));
    if let Some(p) = in_home.as_ref().filter(|p| is_executable(p)) {
        return (Some(p.clone()), None);
    }
    let found = path.iter().map(|d| d.join(name)).find(|p| is_executable(p));
    let warning = in_home.map(|p| {
        let using = found.as_ref().map(|f| format!("using {} from PATH", f.display()));
        format!(
            "SUMO_HOME has no executable {}: {}; point SUMO_HOME at a SUMO installation (the folder with bin/ and \
             data/) or unset it",
            p.display(),
            using.unwrap_or_else(|| "and PATH has none either".into())
        )
    });
    (found, warning)
}

/// Debian installs binaries in /usr/bin and data in /usr/share/sumo; a SUMO build keeps `bin/` beside its data.
pub fn default_sumo_home(binary: &Path) -> Option<PathBuf> {
    let bin_dir = std::fs::canonicalize(binary).ok()?.parent()?.to_path_buf();
    let prefix = bin_dir.parent()?;
    [prefix.join("share/sumo"), prefix.to_path_buf()].into_iter().find(|h| h.join("data/xsd").is_dir())
}

/// Gives a child that runs SUMO code (`sumo`, `netconvert`, an env worker with libsumo) a SUMO_HOME:
/// without one SUMO warns and cannot find its XML schemas. The user's SUMO_HOME is inherited as is.
pub fn set_child_sumo_home(cmd: &mut Command, binary: &Path) {
    if std::env::var_os("SUMO_HOME").is_none() {
        if let Some(home) = default_sumo_home(binary) {
            cmd.env("SUMO_HOME", home);
        }
    }
}

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    p.metadata().map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0).unwrap_or(false)
}

/// The version a SUMO binary reports (`1.15.0`, `1.28.0`), asked once per binary and process.
pub fn sumo_version(binary: &Path) -> Result<String, TraciError> {
    static SEEN: Mutex<Option<HashMap<PathBuf, String>>> = Mutex::new(None);
    if let Some(v) = SEEN.lock().unwrap_or_else(|e| e.into_inner()).get_or_insert_with(HashMap::new).get(binary) {
        return Ok(v.clone());
    }
    let mut cmd = Command::new(binary);
    cmd.arg("--version");
    set_child_sumo_home(&mut cmd, binary);
    let out = cmd
        .output()
        .map_err(|e| TraciError::Start(format!("cannot run {} --version: {e}; {INSTALL_HINT}", binary.display())))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let version = parse_version(&text).ok_or_else(|| {
        TraciError::Start(format!("{} --version printed no version: {}", binary.display(), text.trim()))
    })?;
    SEEN.lock()
        .unwrap_or_else(|e| e.into_inner())
        .get_or_insert_with(HashMap::new)
        .insert(binary.into(), version.clone());
    Ok(version)
}

/// `Eclipse SUMO sumo Version 1.15.0` (1.15) and `Eclipse SUMO sumo 1.28.0` (1.28): the last word of the first line.
fn parse_version(text: &str) -> Option<String> {
    let first = text.lines().find(|l| l.contains("SUMO"))?;
    let last = first.split_whitespace().last()?;
    last.chars().next().is_some_and(|c| c.is_ascii_digit() || c == 'v').then(|| last.to_string())
}

/// The version of the SUMO that `sumo` resolves to now (`1.28.0`).
pub fn current_sumo_version() -> Result<String, TraciError> {
    sumo_version(&find_sumo_tool("sumo")?)
}

/// The SUMO that `sumo` resolves to now, as `SUMO 1.28.0 (/path/bin/sumo)`, for headers and `--version`.
pub fn describe_sumo() -> Result<String, TraciError> {
    let binary = find_sumo_tool("sumo")?;
    Ok(format!("SUMO {} ({})", sumo_version(&binary)?, binary.display()))
}

/// The folder holding the `libsumocpp.so` the libsumo backend uses: `$SUMO_HOME`'s (`lib64/`, `lib/`)
/// when it has one, else Debian's. Canonical, so it can be compared with the folder a shim was built for.
pub fn libsumo_dir() -> Option<PathBuf> {
    super::libsumo_dir::sumo_roots().iter().find_map(|root| super::libsumo_dir::libsumo_lib_dir(root))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions_of_debian_and_pypi_builds_parse() {
        let debian = "Eclipse SUMO sumo Version 1.15.0\n Build features: Linux-5.10.0 x86_64 GNU 12.2.0 Release\n";
        let pypi = "Eclipse SUMO sumo 1.28.0\n Build features: Linux-6.17.0-1022-azure x86_64 GNU 14.2.1\n";
        assert_eq!(parse_version(debian).as_deref(), Some("1.15.0"));
        assert_eq!(parse_version(pypi).as_deref(), Some("1.28.0"));
        assert_eq!(parse_version("Eclipse SUMO sumo v1_20_0+1234-abcdef\n").as_deref(), Some("v1_20_0+1234-abcdef"));
        assert_eq!(parse_version("usage: something else\n"), None);
    }

    /// Regression: a SUMO_HOME without `bin/sumo` was passed over for PATH's without a word.
    #[test]
    fn a_sumo_home_without_the_tool_is_warned_about_and_path_is_used() {
        let root = std::env::temp_dir().join(format!("dqgat-sumo-home-{}", std::process::id()));
        let (home, good, bin) = (root.join("empty-home"), root.join("home"), root.join("on-path"));
        for d in [&home, &good.join("bin"), &bin] {
            std::fs::create_dir_all(d).unwrap();
        }
        for tool in [good.join("bin/sumo"), bin.join("sumo")] {
            std::fs::write(&tool, "#!/bin/sh\n").unwrap();
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&tool, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
        let path = [bin.clone()];
        let (found, warning) = pick_sumo_tool("sumo", Some(&home), &path);
        assert_eq!(found, Some(bin.join("sumo")));
        let w = warning.expect("a warning");
        assert!(w.contains(&home.join("bin/sumo").display().to_string()) && w.contains("from PATH"), "{w}");
        assert_eq!(pick_sumo_tool("sumo", Some(&good), &path), (Some(good.join("bin/sumo")), None), "SUMO_HOME first");
        assert_eq!(pick_sumo_tool("sumo", None, &path), (Some(bin.join("sumo")), None), "no SUMO_HOME: PATH, quietly");
        let (none, w) = pick_sumo_tool("sumo", Some(&home), &[]);
        assert!(none.is_none() && w.is_some_and(|w| w.contains("PATH has none")));
        let _ = std::fs::remove_dir_all(root);
    }
}
