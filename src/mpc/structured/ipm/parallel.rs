//! Two threads for one solve: how many ([`thread_plan`]), how the cones split between them
//! ([`shard_ranges`]), and the helper thread that runs the second shard's passes
//! ([`with_helper`], [`helper_loop`]).
//!
//! The cones split into two shards and every pass (a `Job`) runs on both, the first on the
//! calling thread and the second on a helper thread that lives for the solve. The hand-off is a
//! [`Mailbox`] both threads spin on for a short, bounded while and then park on: a pass takes
//! 10 µs to a few ms, and a blocking wake-up, tens of µs, would cost more than it saves when
//! both threads have a core, while a waiter that keeps spinning takes the CPU from the very
//! thread it waits for when they do not. The helper is kept off the caller's CPU
//! ([`keep_off_cpu`]).
//!
//! Two threads only pay when the helper gets a CPU of its own: the automatic setting asks the
//! kernel how many tasks are runnable ([`other_runnable_tasks`]) and runs both shards on the
//! calling thread when the other CPUs are already busy (with one busy process on a 2-CPU
//! machine two threads were slower than one; docs/structured-solver.md, "Two threads on a busy
//! machine"). The shards' parts of each reduction (`Partial`) are
//! merged in a fixed order (`Solve::each`), so a run is deterministic for a given shard count,
//! with or without the helper thread: the machine's load never changes a closed loop's
//! numbers. A panic on the helper is caught and reported as a failed part.
//!
//! The automatic setting uses two threads from `2 · MIN_CONES_PER_THREAD` = 512 cones
//! (K ≥ 256) on a machine with two or more CPUs; `LARIO_THREADS` overrides it for campaigns
//! that already run one solve per core and for FMU hosts, which cannot reach the solver's
//! settings.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, OnceLock};
use std::thread::Thread;
use std::time::Duration;

use super::isa::Isa;
use super::lanes::LANES;
use super::shard::{HVecs, Job, Partial, Shard};
#[cfg(doc)]
use crate::mpc::structured::StructuredSettings;

/// Cones per shard below which a second thread is not used by the automatic setting
/// (docs/structured-solver.md has the measurements: one thread at K = 1, 10; two at K = 380,
/// 9500).
const MIN_CONES_PER_THREAD: usize = 256;

/// CPUs this process may use, read once: `available_parallelism` reads cgroup files on
/// Linux, which has no place in every solve of a control step.
fn cpu_count() -> usize {
    static CPUS: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *CPUS.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// `LARIO_THREADS`, if set to a positive integer: the thread count the automatic setting
/// (`StructuredSettings::threads = 0`) uses (for campaigns that already run one solve per
/// core, and FMU hosts, which cannot set the solver's settings).
fn threads_from_env() -> Option<usize> {
    std::env::var("LARIO_THREADS")
        .ok()
        .and_then(|x| x.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
}

/// How a solve with `nc` cones runs: in how many shards (which fixes the order of every
/// reduction, so the result) and whether a helper thread runs the second one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct ThreadPlan {
    /// 1 or 2 shards ([`shard_ranges`]).
    pub shards: usize,
    /// Whether a helper thread runs the second shard; otherwise the calling thread runs both,
    /// in the same order, with the same result to the bit.
    pub helper: bool,
}

/// The plan for a solve with `nc` cones: `setting` ([`StructuredSettings::threads`]) if
/// positive, at most 2 shards each on its own thread; for 0 (automatic) `LARIO_THREADS` if set
/// (clamped to 1..=2), else two shards on a machine with two or more CPUs and at least
/// `2 · MIN_CONES_PER_THREAD` cones, else one.
///
/// The automatic setting's shards depend only on the problem and the machine's CPU count, never
/// on its load, so that a closed loop gives the same numbers to the bit however busy the machine
/// is; the load decides only whether the second shard gets a helper thread: not when no CPU is
/// free now ([`other_runnable_tasks`]), and then the calling thread runs both shards.
pub(super) fn thread_plan(setting: usize, nc: usize) -> ThreadPlan {
    let parallel = cpu_count();
    let threads = |n: usize| ThreadPlan {
        shards: n,
        helper: n == 2,
    };
    match setting {
        0 => match threads_from_env() {
            Some(n) => threads(n.clamp(1, 2)),
            None if parallel >= 2 && nc >= 2 * MIN_CONES_PER_THREAD => ThreadPlan {
                shards: 2,
                helper: other_runnable_tasks().is_none_or(|busy| busy < parallel - 1),
            },
            None => threads(1),
        },
        n => threads(n.min(2)),
    }
}

/// Tasks runnable on the machine now besides the calling thread, from the kernel's count in
/// `/proc/loadavg` (its fourth field, `running/total`), read at most every 100 ms; `None` where
/// it cannot be read (not Linux). A solve asks it once, so it costs a few µs against a solve of
/// milliseconds.
fn other_runnable_tasks() -> Option<usize> {
    static LAST: Mutex<Option<(std::time::Instant, usize)>> = Mutex::new(None);
    let mut last = LAST.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((at, busy)) = *last {
        if at.elapsed() < Duration::from_millis(100) {
            return Some(busy);
        }
    }
    let text = std::fs::read_to_string("/proc/loadavg").ok()?;
    let running: usize = text
        .split_whitespace()
        .nth(3)?
        .split('/')
        .next()?
        .parse()
        .ok()?;
    // The count includes the calling thread, which is running while it reads.
    let busy = running.saturating_sub(1);
    *last = Some((std::time::Instant::now(), busy));
    Some(busy)
}

/// The shards' ranges of cones, `(first, count)`, for `threads` threads: one shard, or two
/// whose boundary is on a tile (so that every tile is in one shard), the first the larger.
pub(super) fn shard_ranges(threads: usize, nc: usize) -> Vec<(usize, usize)> {
    let cut = if threads == 2 && nc > LANES {
        (nc / 2).div_ceil(LANES) * LANES
    } else {
        nc
    };
    if cut < nc {
        vec![(0, cut), (cut, nc - cut)]
    } else {
        vec![(0, nc)]
    }
}

/// Runs `solve` on this thread while a helper thread, started here on a CPU other than this
/// thread's, serves the jobs posted for `helper_shard` through the [`Mailbox`] `solve` gets.
/// The helper lives for the call. `None` if no thread could be started; the caller then runs
/// every shard itself.
pub(super) fn with_helper<R>(
    helper_shard: &mut Shard,
    isa: Isa,
    solve: impl FnOnce(&Mailbox) -> R,
) -> Option<R> {
    let mb = Mailbox::new();
    let caller_cpu = current_cpu();
    std::thread::scope(|scope| {
        let mbr = &mb;
        let spawned = std::thread::Builder::new()
            .name("lario-ipm-helper".into())
            .spawn_scoped(scope, move || {
                if let Some(cpu) = caller_cpu {
                    keep_off_cpu(cpu);
                }
                helper_loop(helper_shard, mbr, isa)
            });
        if spawned.is_err() {
            return None;
        }
        // Ends the helper however this thread leaves the scope: on a panic here the scope
        // would otherwise wait for a helper that never gets its `Exit`.
        let _exit = ExitOnDrop(&mb);
        Some(solve(&mb))
    })
}

/// The helper thread's mailbox: a job, the H-vectors it reads, and the result, with
/// sequence numbers the two threads spin on (a solve's passes take 10 µs to a few ms, so a
/// blocking hand-off, tens of µs per wake-up, would cost more than it saves).
pub(super) struct Mailbox {
    posted: AtomicU64,
    done: AtomicU64,
    job: Mutex<(Job, HVecs)>,
    result: Mutex<Partial>,
    /// The thread that posts and waits, unparked when a result is ready.
    caller: Thread,
    /// The helper, unparked when a job is posted (set when it starts).
    helper: OnceLock<Thread>,
}

impl Mailbox {
    fn new() -> Self {
        Mailbox {
            posted: AtomicU64::new(0),
            done: AtomicU64::new(0),
            job: Mutex::new((Job::Exit, HVecs::default())),
            result: Mutex::new(Partial::default()),
            caller: std::thread::current(),
            helper: OnceLock::new(),
        }
    }

    /// Posts a job for the helper.
    pub(super) fn post(&self, job: Job, hv: &HVecs) {
        {
            let mut slot = self.job.lock().unwrap_or_else(|e| e.into_inner());
            slot.0 = job;
            slot.1.clone_from(hv);
        }
        self.posted.fetch_add(1, Ordering::Release);
        // Cheap when the helper is spinning (an atomic swap); a futex wake when it parked.
        if let Some(helper) = self.helper.get() {
            helper.unpark();
        }
    }

    /// Waits for the helper to finish the last posted job and takes its result.
    pub(super) fn wait(&self) -> Partial {
        let target = self.posted.load(Ordering::Relaxed);
        spin_until(|| self.done.load(Ordering::Acquire) >= target);
        std::mem::take(&mut *self.result.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

/// Posts `Exit` to the helper when dropped (see [`with_helper`]).
struct ExitOnDrop<'m>(&'m Mailbox);

impl Drop for ExitOnDrop<'_> {
    fn drop(&mut self) {
        self.0.post(Job::Exit, &HVecs::default());
    }
}

/// Spin iterations before a waiter parks: about 50 µs, longer than the gap between the
/// passes of a solve when both threads have a core, short against a scheduler time slice.
const SPINS_BEFORE_PARK: u32 = 20_000;

/// Longest park before `ready()` is looked at again, a guard against a missed wake-up (the
/// park token makes one unlikely: an unpark before the park is not lost).
const PARK_TIMEOUT: Duration = Duration::from_millis(1);

/// Spins until `ready()`, for a bounded while, then parks until the peer unparks this thread:
/// the helper and the caller each own a core during a solve and rarely park; when they do not
/// (another process took a core) a parked waiter leaves the CPU to the thread it waits for
/// instead of spinning or yielding in a loop against it.
#[inline]
fn spin_until(ready: impl Fn() -> bool) {
    let mut spins = 0u32;
    while !ready() {
        if spins < SPINS_BEFORE_PARK {
            std::hint::spin_loop();
            spins += 1;
        } else {
            std::thread::park_timeout(PARK_TIMEOUT);
        }
    }
}

/// The CPU the calling thread runs on (Linux), to start the helper on another one.
fn current_cpu() -> Option<usize> {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: sched_getcpu has no preconditions.
        let cpu = unsafe { libc::sched_getcpu() };
        if cpu >= 0 {
            return Some(cpu as usize);
        }
    }
    None
}

/// Restricts the calling (helper) thread to the CPUs it may use except `cpu`, if any remain
/// (Linux). Left to the scheduler, a helper spawned per solve can start on the caller's busy
/// CPU, and the two threads then take turns there, slower than one thread
/// (docs/structured-solver.md, "Two threads on a busy machine"); kept off the caller's CPU it
/// runs beside it from the start.
fn keep_off_cpu(cpu: usize) {
    #[cfg(target_os = "linux")]
    // SAFETY: the set is a plain bit mask initialised by sched_getaffinity; the calls only
    // read and write it and this thread's affinity.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let size = std::mem::size_of::<libc::cpu_set_t>();
        if libc::sched_getaffinity(0, size, &mut set) != 0 || cpu >= libc::CPU_SETSIZE as usize {
            return;
        }
        libc::CPU_CLR(cpu, &mut set);
        if libc::CPU_COUNT(&set) > 0 {
            let _ = libc::sched_setaffinity(0, size, &set);
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = cpu;
}

/// The helper thread: runs posted jobs on its shard until `Exit`. A panic in a job is caught
/// and reported as a failed part; the solve checks every part and ends with
/// `StructuredStatus::NumericalError` on a failed one.
fn helper_loop(shard: &mut Shard, mb: &Mailbox, isa: Isa) {
    let _ = mb.helper.set(std::thread::current());
    let mut seen = 0u64;
    loop {
        spin_until(|| mb.posted.load(Ordering::Acquire) > seen);
        seen = mb.posted.load(Ordering::Acquire);
        let (job, hv) = {
            let slot = mb.job.lock().unwrap_or_else(|e| e.into_inner());
            (slot.0, slot.1.clone())
        };
        let out = if job == Job::Exit {
            Partial::new(shard.h)
        } else {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                isa.run_shard(shard, &hv, job)
            }))
            .unwrap_or_else(|_| Partial {
                failed: true,
                interior: false,
                ..Partial::new(shard.h)
            })
        };
        *mb.result.lock().unwrap_or_else(|e| e.into_inner()) = out;
        mb.done.store(seen, Ordering::Release);
        mb.caller.unpark();
        if job == Job::Exit {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::tiny_problem;
    use super::super::{Ipm, Workspace};
    use crate::mpc::structured::{StructuredSettings, StructuredStatus};

    /// Two shards give the same result to the bit whether the helper thread runs the second
    /// or the calling thread runs both (what the automatic setting does when no CPU is free):
    /// the machine's load never changes the numbers.
    #[test]
    fn two_shards_on_one_thread_match_two_threads_to_the_bit() {
        for n_g in [40, 203] {
            let pb = tiny_problem(false, n_g);
            let st = StructuredSettings {
                threads: 2,
                ..StructuredSettings::default()
            };
            let solve = |helper: bool| {
                let mut w = Workspace::default();
                let mut ipm = Ipm::new(&pb, &st, &mut w);
                ipm.helper = helper;
                let out = ipm.run();
                (out, w.shards.len())
            };
            let ((threaded, n2), (serial, n1)) = (solve(true), solve(false));
            assert_eq!((n2, n1), (2, 2), "n_g = {n_g}");
            assert_eq!(threaded.status, StructuredStatus::Converged, "n_g = {n_g}");
            assert_eq!(threaded.iterations, serial.iterations, "n_g = {n_g}");
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&threaded.u), bits(&serial.u), "n_g = {n_g}");
            assert_eq!(bits(&threaded.t), bits(&serial.t), "n_g = {n_g}");
            assert_eq!(
                threaded.pcost.to_bits(),
                serial.pcost.to_bits(),
                "n_g = {n_g}"
            );
        }
    }

    /// Two shards (the second on the helper thread) give the one-shard result: the same plan
    /// and cost up to the rounding of the reductions' order.
    #[test]
    fn two_threads_match_one() {
        for n_g in [11, 40, 203] {
            let pb = tiny_problem(false, n_g);
            let solve = |threads: usize| {
                let st = StructuredSettings {
                    threads,
                    ..StructuredSettings::default()
                };
                let mut w = Workspace::default();
                let out = Ipm::new(&pb, &st, &mut w).run();
                (out, w.shards.len())
            };
            let ((one, n1), (two, n2)) = (solve(1), solve(2));
            assert_eq!((n1, n2), (1, 2), "shards for n_g = {n_g}");
            assert_eq!(one.status, StructuredStatus::Converged, "n_g = {n_g}");
            assert_eq!(two.status, StructuredStatus::Converged, "n_g = {n_g}");
            assert_eq!(one.t.len(), two.t.len());
            let du = one
                .u
                .iter()
                .zip(&two.u)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(du < 1e-8, "n_g = {n_g}: max |Δu| = {du}");
            assert!(
                (one.pcost - two.pcost).abs() <= 1e-9 * one.pcost.abs().max(1.0),
                "n_g = {n_g}: {} vs {}",
                one.pcost,
                two.pcost
            );
        }
    }
}
