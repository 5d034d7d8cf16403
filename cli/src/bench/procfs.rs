//! What the process and the machine report about themselves: resident memory, CPU time
//! and load from `/proc`, the CPU model, the git commit. Every function returns a
//! neutral value (0, zeros, "unknown") where the source is unavailable.

/// Resident set size of this process, bytes: `VmRSS` of `/proc/self/status` (which the
/// kernel gives in kB, whatever the page size); 0 if unavailable.
pub fn resident_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .as_deref()
        .and_then(vm_rss_bytes)
        .unwrap_or(0)
}

/// The `VmRSS:  1234 kB` line of a `/proc/<pid>/status` text, in bytes.
fn vm_rss_bytes(status: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let mut f = line["VmRSS:".len()..].split_whitespace();
    let value: u64 = f.next()?.parse().ok()?;
    match f.next() {
        Some("kB") => Some(value * 1024),
        _ => None,
    }
}

/// The resident set size after handing freed heap memory back to the OS, so that the
/// growth from here measures what is built next, not what an earlier run left free
/// inside the allocator.
pub fn resident_bytes_trimmed() -> u64 {
    release_free_heap();
    resident_bytes()
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn release_free_heap() {
    extern "C" {
        /// glibc: release free heap memory to the OS (every arena); returns 1 if any.
        fn malloc_trim(pad: usize) -> i32;
    }
    // SAFETY: malloc_trim takes no pointers and is safe to call at any time.
    unsafe {
        malloc_trim(0);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn release_free_heap() {}

/// CPU time (user + system) of this process so far, s; 0 if unavailable.
pub fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    let hz = auxv(AT_CLKTCK).unwrap_or(100).max(1);
    (ticks(11) + ticks(12)) as f64 / hz as f64
}

/// `AT_CLKTCK` of the ELF auxiliary vector (clock ticks per second of /proc times).
const AT_CLKTCK: u64 = 17;

/// An entry of this process's ELF auxiliary vector (/proc/self/auxv).
fn auxv(key: u64) -> Option<u64> {
    let aux = std::fs::read("/proc/self/auxv").ok()?;
    aux.chunks_exact(16).find_map(|pair| {
        let k = u64::from_ne_bytes(pair[..8].try_into().ok()?);
        let v = u64::from_ne_bytes(pair[8..].try_into().ok()?);
        (k == key && v > 0).then_some(v)
    })
}

/// The 1-, 5- and 15-minute load averages (/proc/loadavg), or zeros.
pub fn load_average() -> [f64; 3] {
    let s = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut v = s.split_whitespace().map(|x| x.parse().unwrap_or(0.0));
    [
        v.next().unwrap_or(0.0),
        v.next().unwrap_or(0.0),
        v.next().unwrap_or(0.0),
    ]
}

/// "model name (N CPUs)" from /proc/cpuinfo, or "unknown".
pub fn cpu_model() -> String {
    let Ok(info) = std::fs::read_to_string("/proc/cpuinfo") else {
        return "unknown".into();
    };
    let model = info
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .map_or("unknown", str::trim);
    let cpus = info.lines().filter(|l| l.starts_with("processor")).count();
    format!("{model} ({cpus} CPUs)")
}

/// `git rev-parse --short HEAD`, with "-dirty" when tracked files have uncommitted
/// changes; "unknown" outside a git checkout.
pub fn git_commit() -> String {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "--short", "HEAD"]) {
        Some(h) if !h.is_empty() => {
            let dirty = run(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty {
                format!("{h}-dirty")
            } else {
                h
            }
        }
        _ => "unknown".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vm_rss_is_read_in_kilobytes() {
        let status = "Name:\twholearm\nVmHWM:\t  9000 kB\nVmRSS:\t  8192 kB\nThreads:\t3\n";
        assert_eq!(vm_rss_bytes(status), Some(8192 * 1024));
        assert_eq!(vm_rss_bytes("VmRSS:\t12 MB\n"), None, "unknown unit");
        assert_eq!(vm_rss_bytes("Name:\tx\n"), None);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn resident_bytes_matches_statm_times_the_page_size() {
        // The two kernel views of the same RSS: statm counts pages. Allocate and touch
        // 16 MiB so the figure is well above any page-size rounding.
        let block = vec![1u8; 16 << 20];
        let rss = resident_bytes();
        let statm = std::fs::read_to_string("/proc/self/statm").unwrap();
        let pages: u64 = statm.split_whitespace().nth(1).unwrap().parse().unwrap();
        assert!(rss >= 16 << 20, "rss {rss} below the 16 MiB just touched");
        // Other test threads may allocate between the two reads: within 5 %.
        let page = [4096u64, 16384, 65536]
            .into_iter()
            .find(|p| (rss as f64 - (pages * p) as f64).abs() <= 0.05 * rss as f64);
        assert!(
            page.is_some(),
            "rss {rss} bytes is no page size × {pages} pages"
        );
        assert_eq!(block.iter().map(|&b| b as usize).sum::<usize>(), 16 << 20);
    }
}
