//! Embeds libtorch's library directory as an rpath so `dqgat` and the tests load libtorch without the
//! user exporting LD_LIBRARY_PATH. torch-sys reports the directory it linked against through its
//! `links = "tch"` metadata, whether it came from LIBTORCH, LIBTORCH_USE_PYTORCH or LIBTORCH_LIB.
fn main() {
    if let Ok(dir) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
