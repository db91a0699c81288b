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
/// mean and total wall time), or `None` in a build without the `profile` feature. Products of
/// one role and n×k with fewer rows than its largest (SAC's ∂Q/∂a on each critic's own rows)
/// share a line, their rows given as a range.
pub fn report() -> Option<String> {
    #[cfg(feature = "profile")]
    {
        let t = TABLE.lock().unwrap_or_else(|e| e.into_inner());
        let most_rows = |label: &str, n: usize, k: usize| {
            t.iter()
                .filter(|e| e.0 .0 == label && e.0 .1[1..] == [n, k])
                .map(|e| e.0 .1[0])
                .max()
                .unwrap_or(0)
        };
        // (label, rows low, rows high, n, k), calls, ns
        type Line = ((&'static str, usize, usize, usize, usize), u64, u128);
        let mut lines: Vec<Line> = Vec::new();
        for &((label, [m, n, k]), calls, ns) in t.iter() {
            let most = most_rows(label, n, k);
            let same = |l: &Line| {
                let (l_label, _, l_hi, l_n, l_k) = l.0;
                m > 0 && m < most && (l_label, l_n, l_k) == (label, n, k) && l_hi < most
            };
            match lines.iter_mut().find(|l| same(l)) {
                Some(l) => {
                    l.0 .1 = l.0 .1.min(m);
                    l.0 .2 = l.0 .2.max(m);
                    l.1 += calls;
                    l.2 += ns;
                }
                None => lines.push(((label, m, m, n, k), calls, ns)),
            }
        }
        let mut out = String::from("profile: span, calls, mean µs, total ms\n");
        for ((label, lo, hi, n, k), calls, ns) in lines {
            let shape = match (lo, hi) {
                (0, _) => String::new(),
                (lo, hi) if lo == hi => format!(" {lo}×{n}×{k}"),
                (lo, hi) => format!(" {lo}–{hi}×{n}×{k}"),
            };
            out += &format!(
                "{label}{shape}\t{calls}\t{:.1}\t{:.0}\n",
                ns as f64 / calls as f64 / 1e3,
                ns as f64 / 1e6
            );
        }
        Some(out)
    }
    #[cfg(not(feature = "profile"))]
    None
}
