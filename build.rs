//! Two jobs:
//! 1. Embeds libtorch's library directory as an rpath so `dqgat` and the tests load libtorch without
//!    the user exporting LD_LIBRARY_PATH. torch-sys reports the directory it linked against through
//!    its `links = "tch"` metadata, whether it came from LIBTORCH, LIBTORCH_USE_PYTORCH or LIBTORCH_LIB.
//! 2. Builds the libsumo shim (`src/sim/libsumo/shim.cpp`) as a shared library of its own,
//!    `libdqgat_libsumo.so`, linked against SUMO's `libsumocpp`. dqgat loads it with `dlopen` only
//!    when an env runs on libsumo: libsumocpp pulls in ~220 libraries (GUI toolkits included), which
//!    every other command and test should not pay for. SUMO from `$SUMO_HOME` (a build or PyPI's
//!    eclipse-sumo, `include/libsumo` and `lib`/`lib64`) takes precedence over Debian's in /usr.
use std::path::{Path, PathBuf};
use std::process::Command;

fn main() {
    if let Ok(dir) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
    println!("cargo:rerun-if-changed=build.rs");
    build_libsumo_shim();
}

/// Where libsumo's headers and `libsumocpp.so` are: `(include dir, lib dir)`.
fn find_libsumo() -> Option<(PathBuf, PathBuf)> {
    let mut roots = Vec::new();
    if let Some(home) = std::env::var_os("SUMO_HOME") {
        roots.push(PathBuf::from(home));
    }
    roots.push(PathBuf::from("/usr"));
    roots.into_iter().find_map(|root| {
        let include = root.join("include");
        if !include.join("libsumo/libsumo.h").is_file() {
            return None;
        }
        let libs = ["lib64", "lib", "lib/x86_64-linux-gnu", "lib/aarch64-linux-gnu"];
        let lib = libs.iter().map(|l| root.join(l)).find(|d| d.join("libsumocpp.so").is_file())?;
        Some((include, lib))
    })
}

fn build_libsumo_shim() {
    let shim = Path::new("src/sim/libsumo/shim.cpp");
    println!("cargo:rerun-if-changed={}", shim.display());
    println!("cargo:rerun-if-env-changed=SUMO_HOME");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("libdqgat_libsumo.so");
    let Some((include, lib)) = find_libsumo() else {
        println!("cargo:warning=libsumo (include/libsumo/libsumo.h, libsumocpp.so) not found in $SUMO_HOME or /usr: --backend libsumo will report that it is missing; run .ci/setup");
        println!("cargo:rustc-env=DQGAT_LIBSUMO_SHIM=");
        println!("cargo:rustc-env=DQGAT_LIBSUMO_LIBDIR=");
        return;
    };
    let compiler = cc::Build::new().cpp(true).get_compiler();
    let status = Command::new(compiler.path())
        .args(["-std=c++17", "-O2", "-shared", "-fPIC", "-Wall", "-Wextra"])
        .arg("-I")
        .arg(&include)
        .arg(shim)
        .arg("-o")
        .arg(&out)
        .arg("-L")
        .arg(&lib)
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .arg("-lsumocpp")
        .status()
        .unwrap_or_else(|e| panic!("cannot run the C++ compiler {}: {e}", compiler.path().display()));
    assert!(status.success(), "compiling {} failed", shim.display());
    println!("cargo:rustc-env=DQGAT_LIBSUMO_SHIM={}", out.display());
    println!("cargo:rustc-env=DQGAT_LIBSUMO_LIBDIR={}", lib.display());
}
