//! What work needs of the machine, estimated before it starts, so a request that cannot fit
//! is refused with the amount it would need instead of aborting on allocation (or swapping).

/// Memory the kernel says can be allocated without swapping, bytes (Linux `MemAvailable`);
/// None where it cannot be read.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Refuses `what` when it needs more than the memory available; `fix` says how to ask for less.
pub fn check_memory(what: &str, need_bytes: f64, fix: &str) -> Result<(), String> {
    match available_memory() {
        Some(available) if need_bytes > available as f64 => Err(format!(
            "{what} would need about {} of memory, more than the {} available; {fix}",
            human_bytes(need_bytes),
            human_bytes(available as f64)
        )),
        _ => Ok(()),
    }
}

/// `bytes` with a binary unit, e.g. "3.2 GiB".
pub fn human_bytes(bytes: f64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut value = bytes;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < units.len() {
        value /= 1024.0;
        unit += 1;
    }
    format!("{value:.1} {}", units[unit])
}

/// Resident memory of a `dem` run per particle, bytes: `bnp bench scaling` peaks at 1.7 kB
/// per particle on the 121604 bed and 3.6 kB on the 7601 one (its fixed ~27 MB included),
/// a snapshot's contact records and the pair list included (docs/performance.md).
pub const DEM_BYTES_PER_PARTICLE: f64 = 3e3;

/// Cost of one particle-step of `dem` on one thread, seconds: 0.45-0.50 us from 7.6k to 120k
/// spheres on this machine (docs/performance.md).
pub const DEM_SECONDS_PER_PARTICLE_STEP: f64 = 5e-7;

/// The process's peak resident memory so far (`VmHWM` of /proc/self/status), bytes; None
/// where the system does not report it.
pub fn peak_resident_bytes() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_beyond_the_machine_is_refused_with_its_size() {
        let message = check_memory("a test", 1e30, "ask for less").unwrap_err();
        assert!(message.contains("would need about") && message.contains("ask for less"));
        assert!(check_memory("a test", 1.0, "").is_ok());
        assert_eq!(human_bytes(3.0 * 1024.0 * 1024.0 * 1024.0), "3.0 GiB");
    }
}
