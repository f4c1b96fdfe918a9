//! `dqgat eval` when SUMO itself crashes: a trial that kills SUMO on every try (SUMO 1.15 aborts
//! on a failed assertion, `MSLink::blockedByFoe: waitingTime > 0`, in one generated multi-arm
//! junction's trial) is counted as an error and the evaluation goes on; a SUMO that crashes on
//! every trial still fails the command. The crash comes from a `sumo` wrapper in a `SUMO_HOME`
//! of the test's own that aborts whenever its arguments name a scenario folder `crashes-sumo`.

use dqgat::env::OutcomeKind;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A SUMO_HOME whose `bin/sumo` aborts on `crashes-sumo` and runs the real SUMO otherwise.
fn crashing_sumo_home(dir: &Path) -> PathBuf {
    let real = dqgat::traci::install::find_sumo_tool("sumo").unwrap();
    let home = dir.join("sumo-home");
    std::fs::create_dir_all(home.join("bin")).unwrap();
    let data = dqgat::traci::install::default_sumo_home(&real).expect("the real SUMO's data folder").join("data");
    std::os::unix::fs::symlink(data, home.join("data")).unwrap();
    let script =
        format!("#!/bin/sh\ncase \"$*\" in *crashes-sumo*) kill -ABRT $$ ;; esac\nexec {} \"$@\"\n", real.display());
    let sumo = home.join("bin/sumo");
    std::fs::write(&sumo, script).unwrap();
    std::fs::set_permissions(&sumo, std::fs::Permissions::from_mode(0o755)).unwrap();
    home
}

/// A catalog of Int-Left as `int-left` and as `crashes-sumo`.
fn catalog(dir: &Path) -> PathBuf {
    let cat = dir.join("catalog");
    for name in ["int-left", "crashes-sumo"] {
        let to = cat.join(name);
        std::fs::create_dir_all(&to).unwrap();
        for entry in std::fs::read_dir(root().join("sumo-nets/int-left")).unwrap().flatten() {
            std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
        }
        let toml = std::fs::read_to_string(to.join("scenario.toml")).unwrap();
        let routes = root().join("routes/intersection.toml");
        let toml = toml.replace("\"../../routes/intersection.toml\"", &format!("{:?}", routes.display().to_string()));
        std::fs::write(to.join("scenario.toml"), toml).unwrap();
    }
    cat
}

fn eval(home: &Path, catalog: &Path, out: &Path, trials: &str) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dqgat"))
        .args(["eval", "--policy", "constant:40", "--traffic", "regular", "--jobs", "1", "--quiet", "--trials", trials])
        .arg("--catalog")
        .arg(catalog)
        .arg("--out")
        .arg(out)
        .env("SUMO_HOME", home)
        .current_dir(root())
        .output()
        .unwrap()
}

#[test]
fn a_trial_that_crashes_sumo_every_time_is_an_error_and_the_eval_goes_on() {
    let tmp = tempfile::tempdir().unwrap();
    let (home, cat) = (crashing_sumo_home(tmp.path()), catalog(tmp.path()));
    let out = tmp.path().join("results");
    let o = eval(&home, &cat, &out, "2");
    let printed = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{printed}");
    assert!(printed.contains("counted as an error"), "{printed}");
    let r = dqgat::eval::EvalResults::read(&out).unwrap();
    let of = |name: &str| r.records.iter().filter(|t| t.scenario == name).collect::<Vec<_>>();
    let crashed = of("crashes-sumo");
    assert_eq!(crashed.len(), 2);
    for t in crashed {
        assert_eq!(t.outcome, OutcomeKind::Error, "{t:?}");
        assert!(t.detail.starts_with("SUMO died on every try") && t.detail.contains("SIGABRT"), "{}", t.detail);
    }
    let fine = of("int-left");
    assert_eq!(fine.len(), 2);
    assert!(fine.iter().all(|t| t.outcome != OutcomeKind::Error), "{fine:?}");
}

#[test]
fn a_sumo_that_crashes_on_every_trial_still_fails_the_eval() {
    let tmp = tempfile::tempdir().unwrap();
    let (home, cat) = (crashing_sumo_home(tmp.path()), catalog(tmp.path()));
    // 8 trials, 4 of them crashing: past the 3 crashed trials an evaluation this size counts.
    let o = eval(&home, &cat, &tmp.path().join("results"), "4");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    let last = stderr.lines().last().unwrap_or_default();
    assert!(last.starts_with("error: ") && last.contains("SIGABRT"), "{stderr}");
}
