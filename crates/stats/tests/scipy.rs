//! Every statistic against numpy and scipy (tests/fixtures/stats/cases.json, written by
//! scripts/stats-fixtures.py): samples with ties, sizes 3 to 128.

use serde_json::Value;

fn cases() -> Vec<Value> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/fixtures/stats/cases.json"
    );
    let v: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    v["cases"].as_array().unwrap().clone()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        (a - b).abs() <= tol * b.abs().max(1.0),
        "{what}: {a} vs scipy {b}"
    );
}

#[test]
fn ranks_spearman_mann_whitney_and_auc_equal_scipys() {
    for (k, c) in cases().iter().enumerate() {
        let (x, y, z) = (floats(&c["x"]), floats(&c["y"]), floats(&c["z"]));
        assert_eq!(stats::ranks(&x), floats(&c["ranks_x"]), "case {k}: ranks");
        let rho = stats::spearman(&x, &z).unwrap();
        close(
            rho,
            c["spearman_xz"].as_f64().unwrap(),
            1e-12,
            &format!("case {k}: ρ"),
        );
        let m = stats::mann_whitney(&x, &y).unwrap();
        assert_eq!(m.u, c["mwu_u"].as_f64().unwrap(), "case {k}: U");
        close(
            m.p,
            c["mwu_p"].as_f64().unwrap(),
            1e-9,
            &format!("case {k}: p"),
        );
        let a = stats::auc(&x, &y).unwrap();
        close(
            a,
            c["auc"].as_f64().unwrap(),
            1e-14,
            &format!("case {k}: AUC"),
        );
        close(
            stats::median(&x).unwrap(),
            c["median_x"].as_f64().unwrap(),
            0.0,
            &format!("case {k}: median"),
        );
    }
}

/// On numpy's own resamples: each resample's median, and the percentile interval over them.
#[test]
fn bootstrap_interval_on_numpys_resamples_equals_numpys() {
    for (k, c) in cases().iter().enumerate() {
        let x = floats(&c["x"]);
        let meds: Vec<f64> = c["bootstrap_indices"]
            .as_array()
            .unwrap()
            .iter()
            .map(|row| {
                let idx: Vec<usize> = row
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|i| i.as_u64().unwrap() as usize)
                    .collect();
                stats::median(&stats::pick(&x, &idx)).unwrap()
            })
            .collect();
        // exactly (the workspace's serde_json parses floats exactly: `float_roundtrip`); a
        // zero's sign may differ, as numpy's partition orders −0 and +0 as it finds them
        for (r, (m, want)) in meds.iter().zip(floats(&c["bootstrap_medians"])).enumerate() {
            assert!(
                *m == want,
                "case {k}, resample {r}: median {m} vs numpy {want}"
            );
        }
        let (lo, hi) = stats::percentile_interval(&meds, 0.95).unwrap();
        let want = floats(&c["bootstrap_ci"]);
        close(lo, want[0], 1e-12, &format!("case {k}: lower"));
        close(hi, want[1], 1e-12, &format!("case {k}: upper"));
    }
}

/// Our own resampling: the same seed gives the same replicates, another seed others, and for a
/// sample whose statistic is constant under resampling the interval is that value.
#[test]
fn bootstrap_is_seeded_and_exact_on_a_degenerate_sample() {
    let x: Vec<f64> = (0..50).map(|i| (i as f64 * 0.37).sin()).collect();
    let med = |idx: &[usize]| stats::median(&stats::pick(&x, idx));
    let a = stats::bootstrap(x.len(), 300, 7, med);
    assert_eq!(a, stats::bootstrap(x.len(), 300, 7, med));
    assert_ne!(a, stats::bootstrap(x.len(), 300, 8, med));
    let (lo, hi) = stats::percentile_interval(&a, 0.95).unwrap();
    let m = stats::median(&x).unwrap();
    assert!(lo < m && m < hi, "{lo} < {m} < {hi}");
    let ones = vec![2.5; 20];
    let b = stats::bootstrap(20, 100, 1, |idx| stats::median(&stats::pick(&ones, idx)));
    assert_eq!(stats::percentile_interval(&b, 0.95), Some((2.5, 2.5)));
    // two groups that never overlap: every resample's AUC is 1
    let (p, n) = (vec![5.0, 6.0, 7.0], vec![1.0, 2.0]);
    let c = stats::bootstrap2(3, 2, 50, 3, |i, j| {
        stats::auc(&stats::pick(&p, i), &stats::pick(&n, j))
    });
    assert!(c.iter().all(|&v| v == 1.0));
}
