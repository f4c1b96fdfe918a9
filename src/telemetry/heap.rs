//! glibc's allocator, told to keep what a gradient step frees. libtorch allocates a step's
//! activations and gradients through `malloc` and frees them at the step's end. With glibc's
//! default, dynamic thresholds, a training run's learner at times hands much of that back to the
//! OS every step (the heap trimmed by `brk`, blocks `munmap`ed) and takes it back as fresh
//! pages: up to 40K minor page faults a second on its two threads (docs/BENCHMARKS.md, "Where
//! the CPU goes, and page faults"). Fixed thresholds keep freed memory in the process for the
//! next step; the resident size then stays near its peak instead of going up and down.

/// Blocks of this size and more get their own `mmap` (glibc's largest allowed value, 32 MB on
/// 64-bit): the learner's tensors stay in the heap, where freeing them keeps the pages.
const MMAP_THRESHOLD: i32 = 32 << 20;
/// The heap gives memory back to the OS only when this much is free at its top.
const TRIM_THRESHOLD: i32 = 1 << 30;

/// Sets fixed allocator thresholds for this process (which also turns glibc's dynamic
/// adjustment of them off). Returns whether glibc took both.
pub(crate) fn keep_freed_memory() -> bool {
    // SAFETY: mallopt only sets two of glibc's allocator parameters; any thread may call it.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
            && libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
    }
}

/// What glibc's allocator holds, MB, over all its arenas (`mallinfo2`): bytes in blocks handed
/// out and not yet freed (the heap's and the `mmap`ed ones), and bytes freed but kept. A resident
/// size that grows while the first stays flat is the allocator keeping freed memory it cannot
/// reuse (fragmentation), not a leak; a first that grows is memory someone still holds.
pub(crate) fn heap_mb() -> HeapUse {
    // SAFETY: mallinfo2 only reads the allocator's statistics (it locks each arena in turn).
    let m = unsafe { libc::mallinfo2() };
    let mb = |b: usize| b as f64 / 1e6;
    HeapUse { in_use_mb: mb(m.uordblks + m.hblkhd), free_mb: mb(m.fordblks) }
}

/// glibc's allocator's bytes in use and kept free ([`heap_mb`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HeapUse {
    /// Allocated and not freed: `uordblks + hblkhd`.
    pub in_use_mb: f64,
    /// Freed, kept in the arenas for reuse: `fordblks`.
    pub free_mb: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Set in the child process that runs one allocator test alone.
    const ALONE: &str = "DQGAT_MALLOC_TEST_ALONE";

    /// Runs `body` in a fresh copy of this test binary that runs only the test `name` of this
    /// module: the allocator's arenas and counts are the process's, and other tests' threads
    /// allocating meanwhile would move them by any amount.
    fn alone_in_a_process(name: &str, body: impl FnOnce()) {
        if std::env::var_os(ALONE).is_some() {
            return body();
        }
        let module = module_path!().split_once("::").map_or(module_path!(), |(_, rest)| rest);
        let test = format!("{module}::{name}");
        let out = std::process::Command::new(std::env::current_exe().unwrap())
            .args([test.as_str(), "--exact", "--test-threads=1", "--nocapture"])
            .env(ALONE, "1")
            .output()
            .unwrap();
        let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        assert!(out.status.success(), "{test} alone: {text}");
        assert!(text.contains("1 passed"), "{test} ran in the child: {text}");
    }

    /// This thread's minor page faults so far (`/proc/thread-self/stat`, field 10).
    fn minor_faults() -> u64 {
        let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap();
        super::super::procstat::StatFields::parse(&stat).unwrap().field(10).unwrap()
    }

    /// Faults to allocate, fill and free eight 4 MB blocks (32 MB, a gradient step's order).
    fn faults_of_a_step() -> u64 {
        let before = minor_faults();
        let blocks: Vec<Vec<u8>> = (0..8).map(|_| vec![1u8; 4 << 20]).collect();
        std::hint::black_box(&blocks);
        drop(blocks);
        minor_faults() - before
    }

    #[test]
    fn memory_a_step_freed_is_not_faulted_in_again_by_the_next() {
        alone_in_a_process("memory_a_step_freed_is_not_faulted_in_again_by_the_next", || {
            assert!(keep_freed_memory(), "glibc refused a threshold");
            let first = faults_of_a_step();
            let again = faults_of_a_step();
            // glibc's defaults fault all 8,192 pages again here.
            assert!(again < 256, "the next step reuses them: {again} faults (the first had {first})");
        });
    }

    #[test]
    fn heap_use_counts_a_block_held_and_then_freed() {
        alone_in_a_process("heap_use_counts_a_block_held_and_then_freed", || {
            let before = heap_mb();
            let block = vec![7u8; 64 << 20];
            let held = heap_mb();
            std::hint::black_box(&block);
            assert!(held.in_use_mb - before.in_use_mb >= 63.0, "64 MB held: {before:?} then {held:?}");
            drop(block);
            let after = heap_mb();
            assert!(held.in_use_mb - after.in_use_mb >= 63.0, "64 MB freed: {held:?} then {after:?}");
        });
    }
}
