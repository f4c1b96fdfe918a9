//! Three jobs:
//! 1. Embeds libtorch's library directory as an rpath so `dqgat` and the tests load libtorch without
//!    the user exporting LD_LIBRARY_PATH. torch-sys reports the directory it linked against through
//!    its `links = "tch"` metadata, whether it came from LIBTORCH, LIBTORCH_USE_PYTORCH or LIBTORCH_LIB.
//! 2. Builds the libsumo shim (`src/sim/libsumo/shim.cpp`) as a shared library of its own,
//!    `libdqgat_libsumo.so`, linked against SUMO's `libsumocpp`. dqgat loads it with `dlopen` only
//!    when an env runs on libsumo: libsumocpp pulls in ~220 libraries (GUI toolkits included), which
//!    every other command and test should not pay for. One shim per SUMO found (`$SUMO_HOME`, a build
//!    or PyPI's eclipse-sumo with `include/libsumo` and `lib`/`lib64`; Debian's in /usr; those .ci/setup
//!    put in `.deps/`); at run time dqgat loads the one for the SUMO that SUMO_HOME selects.
//! 3. Lists the data a binary outside its checkout still needs (the scenario catalog `sumo-nets/`
//!    and `routes/`, the default model's inference files) for `include_bytes!` (src/data/embedded.rs).
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "src/traci/libsumo_dir.rs"]
mod libsumo_dir;

fn main() {
    if let Ok(dir) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src/traci/libsumo_dir.rs");
    build_libsumo_shim();
    list_embedded_data();
}

/// The default model's files that `--policy dqgat` reads (its manifest, weights and training config).
const EMBEDDED_MODEL: [&str; 3] =
    ["models/dqgat-cpu/checkpoint.json", "models/dqgat-cpu/online.safetensors", "models/dqgat-cpu/config.toml"];

/// Writes `$OUT_DIR/embedded_files.rs`: `FILES`, every file of `sumo-nets/` and `routes/` (hidden
/// ones left out) and [`EMBEDDED_MODEL`], as `(path relative to the checkout, bytes)`, sorted.
fn list_embedded_data() {
    let root = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let mut files: Vec<String> = Vec::new();
    for dir in ["sumo-nets", "routes"] {
        println!("cargo:rerun-if-changed={dir}");
        walk(&root, Path::new(dir), &mut files);
    }
    for f in EMBEDDED_MODEL {
        println!("cargo:rerun-if-changed={f}");
        assert!(root.join(f).is_file(), "{f} is missing: the default model ships in the checkout");
        files.push(f.to_string());
    }
    files.sort();
    let mut text = String::from("/// Every embedded file: its path relative to the checkout, and its bytes.\n");
    text.push_str("pub const FILES: &[(&str, &[u8])] = &[\n");
    for f in &files {
        text.push_str(&format!("    ({f:?}, include_bytes!({:?})),\n", root.join(f).display().to_string()));
    }
    text.push_str("];\n");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("embedded_files.rs");
    std::fs::write(out, text).expect("OUT_DIR is writable");
}

/// Appends every non-hidden file under `root/rel` to `files` (paths relative to `root`, `/`-separated).
fn walk(root: &Path, rel: &Path, files: &mut Vec<String>) {
    let entries = std::fs::read_dir(root.join(rel)).unwrap_or_else(|e| panic!("cannot list {}: {e}", rel.display()));
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') {
            continue;
        }
        let path = rel.join(&name);
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            walk(root, &path, files);
        } else {
            files.push(path.to_string_lossy().replace('\\', "/"));
        }
    }
}

/// Every SUMO with libsumo (headers and `libsumocpp.so`) to build a shim for, `$SUMO_HOME` first:
/// `(include dir, canonical lib dir)`. Besides SUMO_HOME and Debian's /usr, the SUMOs that .ci/setup
/// unpacks into `.deps/eclipse-sumo-*` get one, so a test run can switch SUMO_HOME without a rebuild.
/// The search is `traci::install::libsumo_dir`'s (one file, included below), which picks the shim
/// at run time.
fn find_libsumos() -> Vec<(PathBuf, PathBuf)> {
    let mut roots = libsumo_dir::sumo_roots();
    let deps = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets it")).join(".deps");
    if deps.is_dir() {
        println!("cargo:rerun-if-changed={}", deps.display());
        let mut pypi: Vec<PathBuf> = std::fs::read_dir(&deps)
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with("eclipse-sumo-"))
            .map(|e| e.path().join("sumo"))
            .collect();
        pypi.sort();
        roots.extend(pypi);
    }
    let mut found: Vec<(PathBuf, PathBuf)> = Vec::new();
    for root in roots {
        let Some(lib) = libsumo_dir::libsumo_lib_dir(&root) else { continue };
        if !found.iter().any(|(_, l)| *l == lib) {
            found.push((root.join("include"), lib));
        }
    }
    found
}

fn build_libsumo_shim() {
    let shim = Path::new("src/sim/libsumo/shim.cpp");
    println!("cargo:rerun-if-changed={}", shim.display());
    println!("cargo:rerun-if-env-changed=SUMO_HOME");
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let libsumos = find_libsumos();
    if libsumos.is_empty() {
        println!("cargo:warning=libsumo (include/libsumo/libsumo.h, libsumocpp.so) not found in $SUMO_HOME or /usr: --backend libsumo will report that it is missing; run .ci/setup");
    }
    // `lib dir=shim` pairs, `;`-separated: dqgat loads the shim built for the libsumo SUMO_HOME picks.
    let mut shims = Vec::new();
    for (i, (include, lib)) in libsumos.iter().enumerate() {
        let out = out_dir.join(format!("libsumo-{i}")).join("libdqgat_libsumo.so");
        std::fs::create_dir_all(out.parent().expect("a folder")).expect("OUT_DIR is writable");
        compile_shim(shim, include, lib, &out);
        shims.push(format!("{}={}", lib.display(), out.display()));
    }
    println!("cargo:rustc-env=DQGAT_LIBSUMO_SHIMS={}", shims.join(";"));
}

fn compile_shim(shim: &Path, include: &Path, lib: &Path, out: &Path) {
    let compiler = cc::Build::new().cpp(true).get_compiler();
    let status = Command::new(compiler.path())
        .args(["-std=c++17", "-O2", "-shared", "-fPIC", "-Wall", "-Wextra"])
        .arg("-I")
        .arg(include)
        .arg(shim)
        .arg("-o")
        .arg(out)
        .arg("-L")
        .arg(lib)
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .arg("-lsumocpp")
        .status()
        .unwrap_or_else(|e| panic!("cannot run the C++ compiler {}: {e}", compiler.path().display()));
    assert!(status.success(), "compiling {} against {} failed", shim.display(), include.display());
}
