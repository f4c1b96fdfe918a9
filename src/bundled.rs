//! The small junction bundled into the binary (the same files as tests/nets/cross), so the demo and
//! the benchmarks run from anywhere without a checkout.

use std::path::Path;

const FILES: [(&str, &str); 3] = [
    ("cross.net.xml", include_str!("../tests/nets/cross/cross.net.xml")),
    ("cross.rou.xml", include_str!("../tests/nets/cross/cross.rou.xml")),
    ("dense.rou.xml", include_str!("../tests/nets/cross/dense.rou.xml")),
];

/// The bundled files written to a fresh temporary folder; removed on drop.
pub struct BundledNet {
    dir: tempfile::TempDir,
}

impl BundledNet {
    /// Writes the bundled net and route files (`cross.net.xml`, `cross.rou.xml`, `dense.rou.xml`) to a new
    /// temporary folder.
    pub fn write() -> std::io::Result<Self> {
        let dir = tempfile::Builder::new().prefix("dqgat-net-").tempdir()?;
        for (name, text) in FILES {
            std::fs::write(dir.path().join(name), text)?;
        }
        Ok(Self { dir })
    }

    /// The path of bundled file `name` in the folder.
    pub fn path(&self, name: &str) -> String {
        self.dir.path().join(name).display().to_string()
    }

    /// The temporary folder.
    pub fn dir(&self) -> &Path {
        self.dir.path()
    }
}
