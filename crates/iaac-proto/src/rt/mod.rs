//! Real-time setup of the calling thread: `SCHED_FIFO` priority, CPU affinity, locked memory.
//!
//! Shared by the two ends of the cable: the engine's cycle thread (crates/iaac-engine) and the
//! emulator's serving thread (crates/ecat-sim, `iaac sim --fifo`), so both are set up by the
//! same calls with the same checks and the same refusals.
//!
//! All of this is optional and called once, before the loop starts, from the thread that will
//! run it. Every refusal by the kernel comes back as a typed error with the call's name and
//! `errno` — [`Error::NotPermitted`] with a hint about the missing privilege when it is `EPERM` —
//! never as a panic, so a supervisor can report it and decide to run without.

mod error;
#[cfg(test)]
mod tests;

pub use error::{Error, OsText, Result, last_errno};

/// Lowest `SCHED_FIFO` priority accepted.
pub const MIN_FIFO_PRIORITY: i32 = 1;
/// Highest `SCHED_FIFO` priority accepted.
pub const MAX_FIFO_PRIORITY: i32 = 99;

/// Hint for a refused scheduler change.
const SCHED_HINT: &str =
    "needs CAP_SYS_NICE or an RLIMIT_RTPRIO (ulimit -r) at least the requested priority";
/// Hint for a refused memory lock.
const MLOCK_HINT: &str = "needs CAP_IPC_LOCK or an RLIMIT_MEMLOCK (ulimit -l) large enough";

/// The scheduling policy of a thread, as far as the engine cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// `SCHED_OTHER` (the normal time-sharing policy).
    Other,
    /// `SCHED_FIFO` with this priority (1–99).
    Fifo(i32),
    /// `SCHED_RR` with this priority.
    RoundRobin(i32),
    /// Any other policy (`SCHED_BATCH`, `SCHED_IDLE`, `SCHED_DEADLINE`), by its number.
    OtherPolicy(i32),
}

/// Real-time options for the cycle thread; the default asks for nothing.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtOptions {
    /// `SCHED_FIFO` priority (1–99), or `None` to keep the current policy.
    pub fifo_priority: Option<i32>,
    /// CPUs to pin the thread to, or `None` to keep the current affinity.
    pub cpus: Option<Vec<usize>>,
    /// Lock all current and future memory of the process (`mlockall`), then pre-fault this
    /// many bytes of stack so the cycle takes no page fault on it.
    pub lock_memory: Option<usize>,
    /// Timer slack of the thread, ns (see [`set_timer_slack_ns`]), or `None` to keep it.
    pub timer_slack_ns: Option<u64>,
}

impl RtOptions {
    /// Refuses what can be refused without asking the kernel: a priority outside 1 to 99, a
    /// timer slack outside 1 to 2^32 − 1 ns, an empty CPU list or a CPU beyond `CPU_SETSIZE`.
    /// Whether the process may have them (privileges, online CPUs) is the kernel's to say.
    ///
    /// # Errors
    /// The first refused option, by name.
    pub fn check(&self) -> Result<()> {
        if let Some(p) = self.fifo_priority {
            check_fifo_priority(p)?;
        }
        if let Some(ns) = self.timer_slack_ns {
            check_timer_slack(ns)?;
        }
        if let Some(cpus) = &self.cpus {
            check_cpus(cpus)?;
        }
        Ok(())
    }
}

fn check_cpus(cpus: &[usize]) -> Result<()> {
    if cpus.is_empty() {
        return Err(Error::Core(iaac_core::Error::OutOfRange {
            parameter: "cpus",
            value: 0.0,
            allowed: "a non-empty list of CPU numbers",
        }));
    }
    if let Some(&cpu) = cpus.iter().find(|&&c| c >= cpu_setsize()) {
        return Err(Error::Core(iaac_core::Error::OutOfRange {
            parameter: "cpus",
            value: cpu as f64,
            allowed: "CPU numbers below CPU_SETSIZE (1024)",
        }));
    }
    Ok(())
}

/// Maps an errno from `call` to the crate's error.
fn os_error(call: &'static str, errno: i32, hint: &'static str) -> Error {
    if errno == libc::EPERM {
        Error::NotPermitted { call, errno, hint }
    } else {
        Error::Os { call, errno }
    }
}

/// Checks a `SCHED_FIFO` priority without applying it.
///
/// # Errors
/// [`Error::OutOfRange`] naming `fifo_priority` outside 1 to 99.
pub fn check_fifo_priority(priority: i32) -> Result<i32> {
    if (MIN_FIFO_PRIORITY..=MAX_FIFO_PRIORITY).contains(&priority) {
        Ok(priority)
    } else {
        Err(Error::Core(iaac_core::Error::OutOfRange {
            parameter: "fifo_priority",
            value: f64::from(priority),
            allowed: "1 to 99",
        }))
    }
}

/// Switches the calling thread to `SCHED_FIFO` at `priority`.
///
/// # Errors
/// [`Error::OutOfRange`] for a priority outside 1 to 99 (checked before any system call);
/// [`Error::NotPermitted`] naming `pthread_setschedparam` when the process lacks the privilege.
pub fn set_fifo_priority(priority: i32) -> Result<()> {
    let priority = check_fifo_priority(priority)?;
    set_policy(libc::SCHED_FIFO, priority)
}

/// Returns the calling thread to `SCHED_OTHER` (priority 0).
///
/// # Errors
/// [`Error::Os`] naming `pthread_setschedparam` if the kernel refuses.
pub fn set_normal_scheduling() -> Result<()> {
    set_policy(libc::SCHED_OTHER, 0)
}

fn set_policy(policy: libc::c_int, priority: i32) -> Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pthread_self() is the calling thread, `param` is a valid sched_param. The call
    // returns the error number rather than setting errno.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), policy, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(os_error("pthread_setschedparam", rc, SCHED_HINT))
    }
}

/// The calling thread's scheduling policy and priority.
///
/// # Errors
/// [`Error::Os`] naming `pthread_getschedparam` if the kernel refuses.
pub fn current_policy() -> Result<Policy> {
    let mut policy: libc::c_int = 0;
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: both out-pointers are valid and writable.
    let rc = unsafe { libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param) };
    if rc != 0 {
        return Err(Error::Os {
            call: "pthread_getschedparam",
            errno: rc,
        });
    }
    Ok(match policy {
        libc::SCHED_OTHER => Policy::Other,
        libc::SCHED_FIFO => Policy::Fifo(param.sched_priority),
        libc::SCHED_RR => Policy::RoundRobin(param.sched_priority),
        other => Policy::OtherPolicy(other),
    })
}

/// The number of CPUs a `cpu_set_t` can name.
fn cpu_setsize() -> usize {
    libc::CPU_SETSIZE as usize
}

/// Pins the calling thread to the given CPUs.
///
/// # Errors
/// [`Error::OutOfRange`] naming `cpus` when the list is empty or names a CPU beyond
/// `CPU_SETSIZE`; [`Error::Os`] naming `sched_setaffinity` when the kernel refuses (`EINVAL`:
/// none of the CPUs is online or allowed), [`Error::NotPermitted`] on `EPERM`.
pub fn set_affinity(cpus: &[usize]) -> Result<()> {
    check_cpus(cpus)?;
    // SAFETY: cpu_set_t is a plain bit array; all-zero is the empty set.
    let mut set: libc::cpu_set_t = unsafe { core::mem::zeroed() };
    for &cpu in cpus {
        // SAFETY: `cpu` < CPU_SETSIZE, checked above.
        unsafe { libc::CPU_SET(cpu, &mut set) };
    }
    // SAFETY: pid 0 is the calling thread; `set` is a valid cpu_set_t of the size passed.
    let rc = unsafe { libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set) };
    if rc == 0 {
        Ok(())
    } else {
        Err(os_error("sched_setaffinity", last_errno(), SCHED_HINT))
    }
}

/// The CPUs the calling thread may run on, ascending.
///
/// # Errors
/// [`Error::Os`] naming `sched_getaffinity` if the kernel refuses.
pub fn affinity() -> Result<Vec<usize>> {
    // SAFETY: all-zero is a valid (empty) cpu_set_t.
    let mut set: libc::cpu_set_t = unsafe { core::mem::zeroed() };
    // SAFETY: pid 0 is the calling thread; `set` is writable and of the size passed.
    let rc =
        unsafe { libc::sched_getaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if rc != 0 {
        return Err(Error::Os {
            call: "sched_getaffinity",
            errno: last_errno(),
        });
    }
    // SAFETY: every index is below CPU_SETSIZE.
    Ok((0..cpu_setsize())
        .filter(|&cpu| unsafe { libc::CPU_ISSET(cpu, &set) })
        .collect())
}

/// Locks all current and future pages of the process in RAM (`mlockall(MCL_CURRENT |
/// MCL_FUTURE)`), so the cycle never waits on a page-in, then touches `prefault_stack` bytes of
/// the calling thread's stack so those pages are resident too.
///
/// # Errors
/// [`Error::NotPermitted`] naming `mlockall` for `EPERM` and for `ENOMEM` (the process is over
/// its `RLIMIT_MEMLOCK`, which is a missing privilege too); [`Error::Os`] for anything else.
pub fn lock_memory(prefault_stack: usize) -> Result<()> {
    // SAFETY: plain system call with flag arguments.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        let errno = last_errno();
        return Err(if errno == libc::ENOMEM {
            Error::NotPermitted {
                call: "mlockall",
                errno,
                hint: MLOCK_HINT,
            }
        } else {
            os_error("mlockall", errno, MLOCK_HINT)
        });
    }
    prefault(prefault_stack);
    Ok(())
}

/// Touches `bytes` of stack in 4 KiB steps (at most 1 MiB, well inside a default 8 MiB stack).
#[inline(never)]
fn prefault(bytes: usize) {
    const STEP: usize = 4096;
    const MAX: usize = 1 << 20;
    let pages = bytes.min(MAX) / STEP;
    // Recursion by fixed frames keeps this free of allocation and of variable-length arrays.
    fn touch(pages: usize) {
        let mut frame = [0u8; STEP];
        // black_box keeps the write (and so the page fault) from being optimized away.
        std::hint::black_box(&mut frame)[0] = 1;
        if pages > 1 {
            touch(pages - 1);
        }
        std::hint::black_box(&frame);
    }
    if pages > 0 {
        touch(pages);
    }
}

/// Undoes [`lock_memory`].
///
/// # Errors
/// [`Error::Os`] naming `munlockall` if the kernel refuses.
pub fn unlock_memory() -> Result<()> {
    // SAFETY: plain system call.
    if unsafe { libc::munlockall() } == 0 {
        Ok(())
    } else {
        Err(Error::Os {
            call: "munlockall",
            errno: last_errno(),
        })
    }
}

/// Sets the calling thread's timer slack (`prctl(PR_SET_TIMERSLACK)`), the time by which the
/// kernel may delay its timer wake-ups to batch them. A `SCHED_OTHER` thread has 50 µs by
/// default, which shows up one for one as wake-up jitter; 1 ns asks for none. (Real-time
/// threads ignore the slack.) No privilege is needed.
///
/// # Errors
/// [`Error::OutOfRange`] naming `timer_slack_ns` for 0 (which would mean "back to the default");
/// [`Error::Os`] naming `prctl` if the kernel refuses.
pub fn set_timer_slack_ns(ns: u64) -> Result<()> {
    check_timer_slack(ns)?;
    // SAFETY: PR_SET_TIMERSLACK takes the slack as an unsigned long; the rest are unused.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong, 0, 0, 0) };
    if rc == 0 {
        Ok(())
    } else {
        Err(Error::Os {
            call: "prctl",
            errno: last_errno(),
        })
    }
}

fn check_timer_slack(ns: u64) -> Result<u64> {
    if (1..=u64::from(u32::MAX)).contains(&ns) {
        Ok(ns)
    } else {
        Err(Error::Core(iaac_core::Error::OutOfRange {
            parameter: "timer_slack_ns",
            // Far below 2^53 or refused as a whole: f64 shows the value well enough.
            value: ns as f64,
            allowed: "1 to 4294967295 ns",
        }))
    }
}

/// The calling thread's timer slack, ns.
///
/// # Errors
/// [`Error::Os`] naming `prctl` if the kernel refuses.
pub fn timer_slack_ns() -> Result<u64> {
    // SAFETY: PR_GET_TIMERSLACK takes no arguments and returns the slack.
    let rc = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
    if rc >= 0 {
        Ok(rc as u64)
    } else {
        Err(Error::Os {
            call: "prctl",
            errno: last_errno(),
        })
    }
}

/// Applies `options` to the calling thread, in the order memory lock → affinity → timer slack →
/// priority (so the thread is already on its CPU when it becomes real-time). Stops at the first
/// refusal.
///
/// # Errors
/// The first error of [`lock_memory`], [`set_affinity`] or [`set_fifo_priority`]; the priority
/// is validated before anything is applied.
pub fn apply(options: &RtOptions) -> Result<()> {
    apply_then(options, || ())
}

/// [`apply`], running `placed` once the thread is placed (memory locked, on its CPUs, its timer
/// slack set) and before it becomes real-time: a thread `placed` starts inherits the CPUs and
/// the timer slack, and its memory is locked too (`mlockall` is per process), but not the
/// priority.
///
/// # Errors
/// As [`apply`]; `placed` is not run when a step before it is refused.
pub fn apply_then(options: &RtOptions, placed: impl FnOnce()) -> Result<()> {
    // Everything that can be refused without asking the kernel is refused before any change.
    options.check()?;
    if let Some(bytes) = options.lock_memory {
        lock_memory(bytes)?;
    }
    if let Some(cpus) = &options.cpus {
        set_affinity(cpus)?;
    }
    if let Some(ns) = options.timer_slack_ns {
        set_timer_slack_ns(ns)?;
    }
    placed();
    if let Some(p) = options.fifo_priority {
        set_fifo_priority(p)?;
    }
    Ok(())
}
