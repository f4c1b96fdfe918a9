//! The small junction bundled into the binary (the same files as tests/nets/cross), so the demo and
//! the benchmarks run from anywhere without a checkout.

use std::path::{Path, PathBuf};

const FILES: [(&str, &str); 3] = [
    ("cross.net.xml", include_str!("../tests/nets/cross/cross.net.xml")),
    ("cross.rou.xml", include_str!("../tests/nets/cross/cross.rou.xml")),
    ("dense.rou.xml", include_str!("../tests/nets/cross/dense.rou.xml")),
];

/// The bundled files written to a fresh temporary folder; removed on drop.
pub struct BundledNet {
    dir: PathBuf,
}

impl BundledNet {
    pub fn write() -> std::io::Result<Self> {
        let dir = std::env::temp_dir().join(format!("dqgat-net-{}-{}", std::process::id(), unique()));
        std::fs::create_dir_all(&dir)?;
        for (name, text) in FILES {
            std::fs::write(dir.join(name), text)?;
        }
        Ok(Self { dir })
    }

    pub fn path(&self, name: &str) -> String {
        self.dir.join(name).display().to_string()
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

fn unique() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

impl Drop for BundledNet {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
