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

/// Resident memory of a `dem` engine per particle, bytes: measured with `bnp bench dem` on the
/// 7601 bed (218 MB resident, README "Benchmarks"), rapier's sets and the pair list included.
pub const DEM_BYTES_PER_PARTICLE: f64 = 29e3;

/// Cost of one particle-step of `dem`, seconds: the 7601 bed at ~450 steps/s on one core of
/// this machine (README "Benchmarks").
pub const DEM_SECONDS_PER_PARTICLE_STEP: f64 = 3e-7;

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
