//! `dqgat nets build [--check]`: regenerate every scenario net from its netconvert sources. Each
//! folder's `*.netccfg` (a netconvert configuration: input files, options, output file) is the recipe;
//! `--check` regenerates into a temporary file and fails if a committed net differs.

use super::ScenarioError;
use crate::traci::find_sumo_tool;
use crate::traci::install::set_child_sumo_home;
use std::path::{Path, PathBuf};
use std::process::Command;

/// What `dqgat nets build` did with one net.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NetStatus {
    /// The committed net is what netconvert builds from its recipe.
    UpToDate,
    /// Written (it was missing or differed).
    Rebuilt,
    /// `--check`: the committed net differs from what netconvert builds now.
    Stale,
}

/// One recipe's outcome.
#[derive(Debug, Clone)]
pub struct NetBuild {
    /// The netconvert recipe (`*.netccfg`).
    pub config: PathBuf,
    /// The net it builds (`*.net.xml`).
    pub net: PathBuf,
    /// Up to date, rebuilt or stale.
    pub status: NetStatus,
}

/// Every `*.netccfg` one level below `dir`, sorted.
pub fn net_configs(dir: &Path) -> Result<Vec<PathBuf>, ScenarioError> {
    let mut out = Vec::new();
    for folder in std::fs::read_dir(dir).map_err(|e| ScenarioError::io(dir, e))?.flatten() {
        let Ok(files) = std::fs::read_dir(folder.path()) else { continue };
        out.extend(files.flatten().map(|f| f.path()).filter(|p| p.extension().is_some_and(|x| x == "netccfg")));
    }
    out.sort();
    Ok(out)
}

/// Builds (or with `check`, verifies) every net of the catalog directory.
pub fn build_all(dir: &Path, check: bool) -> Result<Vec<NetBuild>, ScenarioError> {
    let configs = net_configs(dir)?;
    if configs.is_empty() {
        return Err(ScenarioError::Invalid {
            path: dir.to_path_buf(),
            message: "no */*.netccfg net recipes here".into(),
        });
    }
    configs.iter().map(|c| build_one(c, check)).collect()
}

/// Builds one recipe into a temporary file and compares it with the committed net: writes it over
/// the net when it differs, or with `check` reports it stale instead.
pub fn build_one(config: &Path, check: bool) -> Result<NetBuild, ScenarioError> {
    let folder = config.parent().unwrap_or(Path::new("."));
    let text = std::fs::read_to_string(config).map_err(|e| ScenarioError::io(config, e))?;
    let output = output_file(&text).ok_or_else(|| ScenarioError::Invalid {
        path: config.to_path_buf(),
        message: "no <output-file value=\"…\"/>: say which .net.xml this recipe builds".into(),
    })?;
    let net = folder.join(&output);
    let fresh_name = format!(".{output}.{}.tmp", std::process::id());
    let fresh = folder.join(&fresh_name);
    let run = run_netconvert(config, Path::new(&fresh_name));
    let built = run.and_then(|()| std::fs::read_to_string(&fresh).map_err(|e| ScenarioError::io(&fresh, e)));
    let built = match built {
        Ok(b) => b,
        Err(e) => {
            let _ = std::fs::remove_file(&fresh);
            return Err(e);
        }
    };
    let committed = std::fs::read_to_string(&net).ok();
    let same = committed.as_deref().map(comparable) == Some(comparable(&built));
    let status = match (same, check) {
        (true, _) => NetStatus::UpToDate,
        (false, true) => NetStatus::Stale,
        (false, false) => {
            crate::atomic::write(&net, built.as_bytes()).map_err(|e| ScenarioError::io(&net, e))?;
            NetStatus::Rebuilt
        }
    };
    let _ = std::fs::remove_file(&fresh);
    Ok(NetBuild { config: config.to_path_buf(), net, status })
}

/// Runs netconvert in the recipe's folder (`out` is relative to it, like the recipe's own paths).
fn run_netconvert(config: &Path, out: &Path) -> Result<(), ScenarioError> {
    let binary = find_sumo_tool("netconvert")?;
    let folder = config.parent().unwrap_or(Path::new("."));
    let mut cmd = Command::new(&binary);
    cmd.current_dir(folder).arg("-c").arg(config.file_name().unwrap_or_default()).arg("--output-file").arg(out);
    // netconvert validates its inputs against the XSDs under SUMO_HOME; Debian does not set it.
    set_child_sumo_home(&mut cmd, &binary);
    let result = cmd.output().map_err(|e| ScenarioError::Netconvert {
        path: config.to_path_buf(),
        message: format!("cannot run {}: {e}", binary.display()),
    })?;
    if !result.status.success() {
        let message = first_error(&String::from_utf8_lossy(&result.stderr));
        return Err(ScenarioError::Netconvert { path: config.to_path_buf(), message });
    }
    Ok(())
}

/// netconvert's first error with the lines that say where it is (` In file 'x.edg.xml'`,
/// ` At line/column 4/109.`), as one line; else its last line.
fn first_error(stderr: &str) -> String {
    let lines: Vec<&str> = stderr.lines().collect();
    let Some(at) = lines.iter().position(|l| l.starts_with("Error")) else {
        return lines.iter().rev().find(|l| !l.trim().is_empty()).unwrap_or(&"no error output").to_string();
    };
    let context = lines[at + 1..].iter().take_while(|l| l.starts_with(' ') && !l.trim().is_empty());
    std::iter::once(lines[at].trim())
        .chain(context.map(|l| l.trim().trim_end_matches('.')))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The `value` of `<output-file …/>` in a netconvert configuration.
fn output_file(config: &str) -> Option<String> {
    let start = config.find("<output-file")?;
    let rest = &config[start..];
    let v = rest.find("value=\"")? + 7;
    let end = rest[v..].find('"')?;
    Some(rest[v..v + end].to_string())
}

/// A net as compared by `--check`: without netconvert's header comment and with the file format's
/// version blanked. SUMO 1.15 writes `<net version="1.9"`, 1.28 `<net version="1.20"` for the
/// same net (every other byte of our nets is the same), and each SUMO loads either.
fn comparable(net: &str) -> String {
    let net = without_header(net);
    let Some(at) = net.find("<net version=\"") else { return net.to_string() };
    let value = at + "<net version=\"".len();
    let end = net[value..].find('"').map_or(value, |e| value + e);
    format!("{}{}", &net[..value], &net[end..])
}

/// netconvert starts its output with a comment holding the date and the options: not part of the
/// net (`dqgat nets generate` writes a fixed one in its place, also skipped).
pub(crate) fn without_header(net: &str) -> &str {
    match (net.find("<!-- generated "), net.find("-->")) {
        (Some(a), Some(b)) if a < b => &net[b + 3..],
        _ => net,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn netconvert_errors_keep_their_file_and_line() {
        let stderr = "Warning: x\nError: attribute 'speed' is already specified for element 'edge'\n In file \
                      't-junction.edg.xml'\n At line/column 4/109.\n\nError: No edges loaded.\nQuitting (on error).\n";
        assert_eq!(
            first_error(stderr),
            "Error: attribute 'speed' is already specified for element 'edge', In file 't-junction.edg.xml', \
             At line/column 4/109"
        );
        assert_eq!(first_error("Warning: a\nsomething else\n\n"), "something else");
    }

    #[test]
    fn output_file_is_read_from_the_recipe() {
        let cfg = "<configuration><output>\n  <output-file value=\"x.net.xml\"/>\n</output></configuration>";
        assert_eq!(output_file(cfg).as_deref(), Some("x.net.xml"));
        assert_eq!(output_file("<configuration/>"), None);
    }

    #[test]
    fn net_format_version_is_ignored_and_the_rest_compared() {
        let v115 = "<!-- generated on x -->\n<net version=\"1.9\" junctionCornerDetail=\"8\">\n<edge id=\"a\"/>";
        let v128 = "<!-- generated on y -->\n<net version=\"1.20\" junctionCornerDetail=\"8\">\n<edge id=\"a\"/>";
        assert_eq!(comparable(v115), comparable(v128));
        assert_ne!(comparable(v115), comparable(&v128.replace("id=\"a\"", "id=\"b\"")));
        assert_ne!(comparable(v115), comparable(&v128.replace("Detail=\"8\"", "Detail=\"5\"")));
    }

    #[test]
    fn header_comment_with_date_is_ignored() {
        let a = "<?xml?>\n<!-- generated on 2026-01-01 by netconvert\n<options/>\n-->\n<net/>";
        let b = "<?xml?>\n<!-- generated on 2027-05-05 by netconvert\n<options/>\n-->\n<net/>";
        assert_eq!(without_header(a), without_header(b));
        assert_ne!(without_header(a), without_header("<?xml?>\n<!-- generated on x -->\n<net x=\"1\"/>"));
    }
}
