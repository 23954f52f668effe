//! The bench process: its CPUs (the service's thread on one core, the plant on the others)
//! and its resident memory.
//!
//! On Linux from the kernel: `sched_getaffinity` / `sched_setaffinity` and
//! `/proc/self/status`. Elsewhere the bench runs unpinned: no CPU is listed, so nothing is
//! pinned (an explicit pin is refused as unsupported), and the memory is unknown, so the
//! bench reports the one-core scaling without its CPUs and without memory per vehicle.

/// The CPUs this process may run on.
#[cfg(target_os = "linux")]
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: cpu_set_t is plain data; sched_getaffinity writes at most its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

/// The CPUs this process may run on: not known here (only Linux tells), none listed.
#[cfg(not(target_os = "linux"))]
pub fn allowed_cpus() -> Vec<usize> {
    Vec::new()
}

/// Restricts the calling thread (pid 0: the thread, not the process) to `cpus`.
#[cfg(target_os = "linux")]
pub fn pin_current_thread(cpus: &[usize]) -> std::io::Result<()> {
    // SAFETY: as above; sched_setaffinity only reads the set. It is also async-signal-safe,
    // so this may run between fork and exec (`pre_exec`).
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// Restricting a thread to CPUs is Linux's only: with no CPU asked for (what
/// [`allowed_cpus`] lists here) nothing is to be done, any other is refused as unsupported.
#[cfg(not(target_os = "linux"))]
pub fn pin_current_thread(cpus: &[usize]) -> std::io::Result<()> {
    if cpus.is_empty() {
        Ok(())
    } else {
        Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            "CPU affinity is set on Linux only",
        ))
    }
}

/// The resident set size of this process (MB), from /proc/self/status `VmRSS`.
#[cfg(target_os = "linux")]
pub fn rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The resident set size of this process: not known here (only Linux's /proc tells).
#[cfg(not(target_os = "linux"))]
pub fn rss_mb() -> Option<f64> {
    None
}
