//! What one request may ask of the machine: the bounds every size a user gives is checked
//! against before any work (issue 30), shared by the command line and the Python package so
//! both refuse the same request with the same line.
//!
//! - **Memory:** half the memory available when the request starts (`MemAvailable` in
//!   `/proc/meminfo`; 8 GiB where that cannot be read).
//! - **Work:** 2 × 10¹³ multiply-adds, about an hour of our kernels on one core of a 2-core
//!   machine at the small, batch-one products a plant's rollout makes (BENCHMARKS.md), and
//!   minutes at the batched products of a landscape grid. A request's work is counted as the
//!   multiply-adds of its network evaluations (a plant step counts [`PLANT_STEP_COST`] beside
//!   its policy's).
//!
//! `RLSCAPE_MEMORY_BUDGET` and `RLSCAPE_WORK_BUDGET` (bytes; multiply-adds) replace the two, so
//! a test can reach a bound in a second, and a user with a larger machine or more patience can
//! lift them. A refusal names the field and the largest value that fits.

/// Multiply-adds one request may plan.
pub const WORK_BUDGET: f64 = 2e13;
/// A plant step's own cost in multiply-adds (an RK4 step of a dozen states, its cost and
/// failure tests), beside the network evaluations it asks for.
pub const PLANT_STEP_COST: f64 = 200.0;

/// The memory one request may plan to hold, in bytes.
pub fn memory_budget() -> u64 {
    if let Some(b) = env_number("RLSCAPE_MEMORY_BUDGET") {
        return b as u64;
    }
    let avail = std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
        m.lines()
            .find(|l| l.starts_with("MemAvailable:"))
            .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
            .map(|kib| kib * 1024)
    });
    avail.unwrap_or(16 << 30) / 2
}

/// The multiply-adds one request may plan.
pub fn work_budget() -> f64 {
    env_number("RLSCAPE_WORK_BUDGET").unwrap_or(WORK_BUDGET)
}

fn env_number(key: &str) -> Option<f64> {
    std::env::var(key)
        .ok()?
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && *v > 0.0)
}

/// The work budget in words, for a refusal.
pub fn work_budget_words() -> String {
    let b = work_budget();
    if b == WORK_BUDGET {
        format!("one request's work budget of {b:.0e} multiply-adds (about an hour here; RLSCAPE_WORK_BUDGET lifts it)")
    } else {
        format!("one request's work budget of {b:.0e} multiply-adds (RLSCAPE_WORK_BUDGET)")
    }
}

/// The largest `value` whose cost `per_unit × value` fits in `budget` (0 when not one does).
fn largest(budget: f64, per_unit: f64) -> u64 {
    if per_unit <= 0.0 {
        return u64::MAX;
    }
    let k = (budget / per_unit).floor();
    if k >= u64::MAX as f64 {
        u64::MAX
    } else {
        k as u64
    }
}

/// `field value` costs `per_unit` multiply-adds for each unit of `value` (everything else
/// of the request fixed): refused when that passes the work budget, naming the largest value
/// that fits. `what` says in a few words what a unit is ("plant steps of 256 plants").
pub fn check_work(field: &str, value: u64, per_unit: f64, what: &str) -> Result<(), String> {
    let max = largest(work_budget(), per_unit);
    if value <= max {
        return Ok(());
    }
    Err(format!(
        "{field} {value}: {what} come to about {:.1e} multiply-adds, beyond {}; use at most {field} {max}",
        value as f64 * per_unit,
        work_budget_words()
    ))
}

/// A request whose work is `per` multiply-adds times the product of its sizes, each
/// `(field, value, squared)` (a squared one is a grid's points an axis, counted n²), against
/// the work budget. When it does not fit, the first size that alone (the others 1) passes the
/// budget is named, else the last, with the largest value that fits beside the others as
/// asked: so that value is accepted and the next refused.
pub fn check_product(sizes: &[(&str, u64, bool)], per: f64, what: &str) -> Result<(), String> {
    let count = |v: u64, sq: bool| if sq { (v as f64).powi(2) } else { v as f64 };
    let total: f64 = per
        * sizes
            .iter()
            .map(|&(_, v, sq)| count(v, sq))
            .product::<f64>();
    let budget = work_budget();
    if total <= budget || sizes.is_empty() {
        return Ok(());
    }
    let i = sizes
        .iter()
        .position(|&(_, v, sq)| per * count(v, sq) > budget)
        .unwrap_or(sizes.len() - 1);
    let (field, value, sq) = sizes[i];
    let others: f64 = sizes
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != i)
        .map(|(_, &(_, v, sq))| count(v, sq))
        .product();
    let room = budget / (per * others);
    let max = if sq { room.sqrt() } else { room }.floor();
    Err(format!(
        "{field} {value}: {what} come to about {total:.1e} multiply-adds, beyond {}; use at most {field} {max:.0}",
        work_budget_words()
    ))
}

/// `field value` holds `per_unit` bytes for each unit of `value`: refused when that passes the
/// memory budget, naming the largest value that fits.
pub fn check_memory(field: &str, value: u64, per_unit: f64, what: &str) -> Result<(), String> {
    let budget = memory_budget();
    let max = largest(budget as f64, per_unit);
    if value <= max {
        return Ok(());
    }
    Err(format!(
        "{field} {value}: {what} need about {}, more than half this machine's available memory ({}); use at most {field} {max}",
        bytes(value as f64 * per_unit),
        bytes(budget as f64)
    ))
}

/// `b` bytes in words: "3.2 GB", "512 MB".
pub fn bytes(b: f64) -> String {
    if b >= 1e15 {
        format!("{:.1e} GB", b / 1e9)
    } else if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else {
        format!("{:.0} MB", (b / 1e6).max(1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_value_that_fits_is_accepted_and_the_next_refused() {
        let per = 3.0e7;
        let max = largest(WORK_BUDGET, per);
        assert_eq!(max, 666_666);
        assert!(max as f64 * per <= WORK_BUDGET && (max + 1) as f64 * per > WORK_BUDGET);
        if std::env::var_os("RLSCAPE_WORK_BUDGET").is_none() {
            assert!(check_work("--plants", max, per, "steps").is_ok());
            let e = check_work("--plants", max + 1, per, "steps").unwrap_err();
            assert!(e.ends_with("use at most --plants 666666"), "{e}");
        }
        // an estimate past u64 does not wrap
        assert_eq!(largest(1e30, 1e-3), u64::MAX);
        let e = check_memory("--grid", u64::MAX, 1e12, "points").unwrap_err();
        assert!(e.contains("GB") && e.contains("use at most --grid"), "{e}");
    }
}
