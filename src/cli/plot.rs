//! `dqgat plot DIR`: a training run's learning curves (mean reward and success rate of the last 100
//! episodes against env steps) from its `scalars.csv`, during or after the run.

use std::path::PathBuf;

/// Draws `DIR/curves.svg` and `DIR/curves.png` and prints their paths.
pub fn plot(dir: PathBuf) -> anyhow::Result<()> {
    let written = dqgat::train::curves::plot_dir(&dir).map_err(anyhow::Error::msg)?;
    for path in written {
        println!("{}", path.display());
    }
    Ok(())
}
