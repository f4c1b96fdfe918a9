//! What a training or imitation run measures about itself and how it is shown: scalars written
//! to `scalars.csv` and TensorBoard event files ([`scalars`], [`events`]), the curves drawn from
//! them ([`curves`], one run; [`compare`], several), the process's and the machine's CPU, memory
//! and page faults from `/proc` (`procstat`) and glibc's allocator (`heap`). It reads nothing
//! of the trainer: [`crate::train`] and [`crate::train::imitate`] write through it, `dqgat plot`
//! and the benchmarks read through it.

pub mod compare;
pub mod curves;
pub mod events;
pub(crate) mod heap;
pub(crate) mod procstat;
pub mod scalars;
