//! Where the CPU went, from Linux `/proc`, read once per log interval: the whole machine's idle
//! and stolen time, this process's threads by role (learner, actors, inference), what ran
//! outside it (the SUMO processes and anything else), its page faults and how often the
//! learner was preempted; and two canaries of the machine's own speed. A slowdown of the
//! learner then shows whether it got less CPU (preempted, others busier), did less with the CPU
//! it got (faults, caches), or ran on a slower machine (the canaries).

use super::scalars;

/// The machine's CPU time since boot, in clock ticks over all cores (`/proc/stat`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct CpuTicks {
    /// Idle and waiting for I/O.
    idle: u64,
    /// Taken by the hypervisor for other guests while this one wanted to run.
    steal: u64,
    /// All of it.
    total: u64,
}

impl CpuTicks {
    fn now() -> Option<CpuTicks> {
        CpuTicks::parse(&std::fs::read_to_string("/proc/stat").ok()?)
    }

    /// The first (`cpu`, all cores) line: user nice system idle iowait irq softirq steal ….
    fn parse(stat: &str) -> Option<CpuTicks> {
        let line = stat.lines().next()?.strip_prefix("cpu ")?;
        let ticks: Vec<u64> = line.split_whitespace().map(str::parse).collect::<Result<_, _>>().ok()?;
        // guest and guest_nice (fields 9 and 10) are already counted in user and nice.
        let total = ticks.iter().take(8).sum();
        Some(CpuTicks { idle: ticks.get(3)? + ticks.get(4)?, steal: *ticks.get(7)?, total })
    }

    /// Ticks some process ran.
    fn busy(&self) -> u64 {
        self.total - self.idle - self.steal
    }

    /// The shares of the ticks since `then` that were idle and stolen (none if no tick passed).
    fn shares_since(&self, then: &CpuTicks) -> Option<(f64, f64)> {
        let total = self.total.checked_sub(then.total).filter(|&t| t > 0)? as f64;
        let idle = self.idle.saturating_sub(then.idle) as f64 / total;
        Some((idle, self.steal.saturating_sub(then.steal) as f64 / total))
    }
}

/// One thread's `/proc/self/task/<tid>/stat`, the fields used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct ThreadStat<'a> {
    name: &'a str,
    /// User plus system time, ticks.
    cpu: u64,
}

/// A `/proc/…/stat` line, `pid (comm) state ppid …`, split into the name and field `n` (counted
/// from 1 as proc(5) does). comm may hold spaces and parentheses, so the fields are counted from
/// the last `)`.
pub(crate) struct StatFields<'a> {
    name: &'a str,
    rest: Vec<&'a str>,
}

impl<'a> StatFields<'a> {
    pub(crate) fn parse(stat: &'a str) -> Option<StatFields<'a>> {
        let (head, rest) = stat.rsplit_once(')')?;
        Some(StatFields { name: head.split_once('(')?.1, rest: rest.split_whitespace().collect() })
    }

    /// Field `n` (3 is the state, 10 minflt, 12 majflt, 14 utime, 15 stime) as a number.
    pub(crate) fn field(&self, n: usize) -> Option<u64> {
        self.rest.get(n.checked_sub(3)?)?.parse().ok()
    }
}

/// A thread's name and CPU time (utime + stime, fields 14 and 15).
fn parse_thread_stat(stat: &str) -> Option<ThreadStat<'_>> {
    let f = StatFields::parse(stat)?;
    Some(ThreadStat { name: f.name, cpu: f.field(14)? + f.field(15)? })
}

/// `/proc/self/stat`'s page faults (fields 10 and 12, the exited threads' included) and CPU
/// time (14 and 15).
fn parse_process_stat(stat: &str) -> Option<(u64, u64, u64)> {
    let f = StatFields::parse(stat)?;
    Some((f.field(10)?, f.field(12)?, f.field(14)? + f.field(15)?))
}

/// The `nonvoluntary_ctxt_switches` line of a `/proc/…/status`: times the scheduler took the
/// CPU away from a thread that wanted to go on.
fn parse_preemptions(status: &str) -> Option<u64> {
    status.lines().find_map(|l| l.strip_prefix("nonvoluntary_ctxt_switches:")?.trim().parse().ok())
}

/// Which role a thread plays, from its name. The intra-op threads libtorch starts inherit the
/// name of the thread that started them, so they count with it.
fn role(name: &str) -> Role {
    if name.starts_with("actor-") {
        Role::Actors
    } else if name == "inference" {
        Role::Inference
    } else {
        Role::Learner
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    /// The learner's thread (the one that started training), its intra-op threads, and the rest.
    Learner,
    /// `actor-N` threads.
    Actors,
    /// The batching inference thread and its intra-op threads.
    Inference,
}

/// This process's CPU ticks by role, its page faults, and its learner threads' preemptions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct ProcessTicks {
    learner: u64,
    actors: u64,
    inference: u64,
    /// The whole process's CPU ticks, its exited threads' included.
    total: u64,
    minor_faults: u64,
    major_faults: u64,
    learner_preemptions: u64,
}

impl ProcessTicks {
    fn now() -> Option<ProcessTicks> {
        let (minor_faults, major_faults, total) =
            parse_process_stat(&std::fs::read_to_string("/proc/self/stat").ok()?)?;
        let mut t = ProcessTicks { total, minor_faults, major_faults, ..ProcessTicks::default() };
        for task in std::fs::read_dir("/proc/self/task").ok()?.flatten() {
            // A thread may exit between the listing and the read: it is skipped.
            let Ok(stat) = std::fs::read_to_string(task.path().join("stat")) else { continue };
            let Some(thread) = parse_thread_stat(&stat) else { continue };
            match role(thread.name) {
                Role::Actors => t.actors += thread.cpu,
                Role::Inference => t.inference += thread.cpu,
                Role::Learner => {
                    t.learner += thread.cpu;
                    let status = std::fs::read_to_string(task.path().join("status")).unwrap_or_default();
                    t.learner_preemptions += parse_preemptions(&status).unwrap_or(0);
                }
            }
        }
        Some(t)
    }
}

/// The machine's and this process's counters at one moment.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Snapshot {
    machine: Option<CpuTicks>,
    process: Option<ProcessTicks>,
}

impl Snapshot {
    pub(crate) fn now() -> Snapshot {
        Snapshot { machine: CpuTicks::now(), process: ProcessTicks::now() }
    }

    /// The scalars of the `dt` seconds since `then`, with `hz` ticks per second: shares of the
    /// machine, cores busy by role and outside this process, faults and preemptions per second.
    /// A counter that went down (a thread exited) gives 0, not a negative rate.
    pub(crate) fn rows_since(&self, then: &Snapshot, dt: f64, hz: f64) -> Vec<(&'static str, f64)> {
        let mut rows = Vec::new();
        if let (Some(now), Some(was)) = (self.machine, then.machine) {
            if let Some((idle, steal)) = now.shares_since(&was) {
                rows.extend([(scalars::CPU_IDLE_SHARE, idle), (scalars::CPU_STEAL_SHARE, steal)]);
            }
        }
        let (Some(now), Some(was)) = (self.process, then.process) else { return rows };
        let per_s = |a: u64, b: u64| a.saturating_sub(b) as f64 / dt;
        let cores = |a: u64, b: u64| per_s(a, b) / hz;
        rows.extend([
            (scalars::CORES_LEARNER, cores(now.learner, was.learner)),
            (scalars::CORES_ACTORS, cores(now.actors, was.actors)),
            (scalars::CORES_INFERENCE, cores(now.inference, was.inference)),
            (scalars::MINOR_FAULTS_PER_S, per_s(now.minor_faults, was.minor_faults)),
            (scalars::MAJOR_FAULTS_PER_S, per_s(now.major_faults, was.major_faults)),
            (scalars::LEARNER_PREEMPTIONS_PER_S, per_s(now.learner_preemptions, was.learner_preemptions)),
        ]);
        if let (Some(m), Some(w)) = (self.machine, then.machine) {
            let outside = m.busy().saturating_sub(w.busy()).saturating_sub(now.total.saturating_sub(was.total));
            rows.push((scalars::CORES_OUTSIDE, outside as f64 / dt / hz));
        }
        rows
    }
}

/// How long this thread takes for two fixed pieces of work, µs, the best of three tries (a try
/// that the scheduler interrupted is slower, so the best is the machine's speed): integer
/// arithmetic in registers, then a sum over 8 MB (past the caches, so memory bandwidth). If
/// they grow during a run while the process's CPU share does not, the machine itself got
/// slower (the host's other tenants, or its clock), not the training.
pub(crate) fn canary_us() -> (f64, f64) {
    static BUFFER: std::sync::OnceLock<Vec<u64>> = std::sync::OnceLock::new();
    let buffer = BUFFER.get_or_init(|| (0..1u64 << 20).collect());
    let best = |work: &dyn Fn() -> u64| {
        let time = || {
            let start = std::time::Instant::now();
            std::hint::black_box(work());
            start.elapsed().as_secs_f64() * 1e6
        };
        (0..3).map(|_| time()).fold(f64::INFINITY, f64::min)
    };
    // black_box: the bounds unknown to the compiler, which would otherwise fold the loop away.
    let alu = || {
        let n = std::hint::black_box(200_000u64);
        (0..n).fold(std::hint::black_box(1u64), |x, i| x.wrapping_mul(6364136223846793005).wrapping_add(i))
    };
    let memory = || buffer.iter().fold(0u64, |sum, &v| sum.wrapping_add(std::hint::black_box(v)));
    (best(&alu), best(&memory))
}

/// Clock ticks per second of `/proc`'s CPU times.
pub(crate) fn ticks_per_s() -> f64 {
    // SAFETY: sysconf reads a constant and has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if hz > 0 {
        hz as f64
    } else {
        100.0
    }
}

/// This process's resident memory, MB (`/proc/self/statm`).
pub(crate) fn resident_mb() -> Option<f64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: f64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * page_bytes() / 1e6)
}

/// The kernel's page size, bytes (`statm` counts pages): 4 KiB on x86-64, 16 or 64 KiB on some
/// ARM kernels.
fn page_bytes() -> f64 {
    // SAFETY: sysconf only reads a system constant.
    let size = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    if size > 0 {
        size as f64
    } else {
        4096.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_ticks_read_the_all_cores_line_and_give_idle_and_stolen_shares() {
        let stat = "cpu  100 0 20 300 10 0 10 60 40 0\ncpu0 50 0 10 150 5 0 5 30 20 0\n";
        let then = CpuTicks::parse(stat).unwrap();
        assert_eq!(then, CpuTicks { idle: 310, steal: 60, total: 500 }, "guest time is inside user time");
        let now = CpuTicks { idle: 360, steal: 70, total: 600 };
        assert_eq!(now.shares_since(&then), Some((0.5, 0.1)));
        assert_eq!(now.shares_since(&now), None, "no tick passed");
        assert_eq!(CpuTicks::parse("intr 1 2\n"), None);
    }

    #[test]
    fn thread_stats_are_read_past_a_name_with_spaces_and_parentheses() {
        let stat = "4242 (actor-3 (x) y) S 1 4242 4242 0 -1 4194368 812 0 3 0 1500 250 0 0 20 0 9 0 77 0 0\n";
        assert_eq!(parse_thread_stat(stat), Some(ThreadStat { name: "actor-3 (x) y", cpu: 1750 }));
        assert_eq!(parse_process_stat(stat), Some((812, 3, 1750)), "minflt, majflt, utime + stime");
        assert_eq!(parse_thread_stat("4242 dqgat S 1"), None);
        let status = "Name:\tdqgat\nvoluntary_ctxt_switches:\t12\nnonvoluntary_ctxt_switches:\t34\n";
        assert_eq!(parse_preemptions(status), Some(34));
    }

    #[test]
    fn threads_count_with_their_role_by_name() {
        assert_eq!(role("actor-0"), Role::Actors);
        assert_eq!(role("actor-11"), Role::Actors);
        assert_eq!(role("inference"), Role::Inference);
        assert_eq!(role("dqgat"), Role::Learner, "the main thread trains");
        assert_eq!(role("learner"), Role::Learner, "the distributed lead's learner thread");
    }

    #[test]
    fn snapshot_rows_give_cores_by_role_outside_the_process_and_rates() {
        let machine = |busy: u64, idle: u64| Some(CpuTicks { idle, steal: 0, total: busy + idle });
        let process = |learner: u64, actors: u64, minor: u64, preempted: u64| {
            Some(ProcessTicks {
                learner,
                actors,
                inference: 10,
                total: learner + actors + 10,
                minor_faults: minor,
                major_faults: 0,
                learner_preemptions: preempted,
            })
        };
        let then = Snapshot { machine: machine(1000, 500), process: process(400, 300, 5000, 7) };
        // 10 s at 100 ticks/s on 2 cores: 2000 ticks, 1600 busy, of them 900 in this process.
        let now = Snapshot { machine: machine(2600, 900), process: process(1000, 600, 15000, 27) };
        let rows: std::collections::HashMap<_, _> = now.rows_since(&then, 10.0, 100.0).into_iter().collect();
        assert_eq!(rows[scalars::CPU_IDLE_SHARE], 0.2);
        assert_eq!(rows[scalars::CORES_LEARNER], 0.6);
        assert_eq!(rows[scalars::CORES_ACTORS], 0.3);
        assert_eq!(rows[scalars::CORES_INFERENCE], 0.0);
        assert_eq!(rows[scalars::CORES_OUTSIDE], 0.7, "1600 busy ticks less the process's 900");
        assert_eq!(rows[scalars::MINOR_FAULTS_PER_S], 1000.0);
        assert_eq!(rows[scalars::LEARNER_PREEMPTIONS_PER_S], 2.0);
        let fewer = Snapshot { machine: then.machine, process: process(300, 300, 5000, 7) };
        let rows: std::collections::HashMap<_, _> = fewer.rows_since(&then, 10.0, 100.0).into_iter().collect();
        assert_eq!(rows[scalars::CORES_LEARNER], 0.0, "a thread that exited does not make a negative rate");
        assert!(!rows.contains_key(scalars::CPU_IDLE_SHARE), "no machine tick passed");
    }

    #[test]
    fn this_process_is_read_live_and_its_threads_have_a_role() {
        let p = ProcessTicks::now().expect("/proc/self is readable on Linux");
        let hz = ticks_per_s();
        assert!(hz >= 1.0);
        // Burn CPU on this thread so its ticks grow past a tick of resolution.
        let start = std::time::Instant::now();
        let mut x = 0u64;
        while start.elapsed().as_millis() < 200 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        let q = ProcessTicks::now().unwrap();
        assert!(q.total > p.total, "the process's CPU time grew: {} → {}", p.total, q.total);
        assert!(q.learner > p.learner, "this test's thread counts as the learner's: {} → {}", p.learner, q.learner);
        assert!(resident_mb().unwrap() > 1.0);
    }

    #[test]
    fn the_canary_times_both_pieces_of_work() {
        let (alu, memory) = canary_us();
        assert!(alu.is_finite() && alu > 1.0, "200K multiply-adds take more than a µs: {alu}");
        assert!(memory.is_finite() && memory > 1.0, "8 MB take more than a µs: {memory}");
    }
}
