//! Where a training step's time goes: wall time per labelled span (a step's phases, each large
//! product by its role and shape), summed over a run. Compiled in only with the `profile`
//! feature (`cargo build --release -p rlscape --features profile`); without it a span is an
//! empty value and [`report`] is `None`, so the default build carries no timer at all.
//!
//! A span times the thread it runs on, so the phases of a step add up to the step's wall time
//! and the products inside them (on either core) add up to their CPU time. A product's span
//! is the packed (`gemm`-path) layer product with its bias: the bias copied into a forward's
//! output, or summed into a weight gradient's bias part; the small layers' blocked kernels
//! are timed only inside their phase.

/// Times its scope under `label` and `shape` (zeros for a phase: [`phase`]) when dropped.
#[must_use = "a span times the scope it is held in"]
pub struct Span {
    #[cfg(feature = "profile")]
    key: (&'static str, [usize; 3]),
    #[cfg(feature = "profile")]
    start: std::time::Instant,
}

#[cfg(feature = "profile")]
type Table = Vec<((&'static str, [usize; 3]), u64, u128)>;

#[cfg(feature = "profile")]
static TABLE: std::sync::Mutex<Table> = std::sync::Mutex::new(Vec::new());

#[inline(always)]
pub fn span(label: &'static str, shape: [usize; 3]) -> Span {
    #[cfg(feature = "profile")]
    {
        Span {
            key: (label, shape),
            start: std::time::Instant::now(),
        }
    }
    #[cfg(not(feature = "profile"))]
    {
        let _ = (label, shape);
        Span {}
    }
}

/// [`span`] for a phase of a step, which has no shape.
#[inline(always)]
pub fn phase(label: &'static str) -> Span {
    span(label, [0; 3])
}

#[cfg(feature = "profile")]
impl Drop for Span {
    fn drop(&mut self) {
        let ns = self.start.elapsed().as_nanos();
        // a poisoned table only means another thread panicked while holding it
        let mut t = TABLE.lock().unwrap_or_else(|e| e.into_inner());
        match t.iter_mut().find(|e| e.0 == self.key) {
            Some(e) => {
                e.1 += 1;
                e.2 += ns;
            }
            None => t.push((self.key, 1, ns)),
        }
    }
}

/// The spans so far, one line each in order of first use (label, m×n×k for a product, calls,
/// mean and total wall time), or `None` in a build without the `profile` feature.
pub fn report() -> Option<String> {
    #[cfg(feature = "profile")]
    {
        let t = TABLE.lock().unwrap_or_else(|e| e.into_inner());
        let mut out = String::from("profile: span, calls, mean µs, total ms\n");
        for ((label, [m, n, k]), calls, ns) in t.iter() {
            let shape = if *m == 0 {
                String::new()
            } else {
                format!(" {m}×{n}×{k}")
            };
            out += &format!(
                "{label}{shape}\t{calls}\t{:.1}\t{:.0}\n",
                *ns as f64 / *calls as f64 / 1e3,
                *ns as f64 / 1e6
            );
        }
        Some(out)
    }
    #[cfg(not(feature = "profile"))]
    None
}
