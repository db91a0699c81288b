//! `rlscape simulate`'s figure: the PD baseline's states and torques (thesis Fig. 2.5).

use super::{panel, series};
use crate::Result;
use figures::Panel;
use std::path::Path;

/// The PD baseline's panels: one a quantity. The three axes' traces nearly coincide (φ and ψ,
/// ω₁ and ω₃, and the three torques stay within 1 % of their panel's range of one another: the
/// preset turns every axis by ±0.1 rad and the disturbance is the same on each), so in a panel
/// of three a trace drawn later hid the one under it.
fn pd_panels(r: &plants::PdResult) -> Vec<Panel> {
    let state = |i: usize, what: &str, unit: &str| {
        let name = ["φ", "θ", "ψ", "ω₁", "ω₂", "ω₃"][i];
        panel(
            &format!("{what} {name}"),
            &format!("{name} [{unit}]"),
            vec![series(
                name,
                r.t.iter().zip(&r.states).map(|(t, x)| (*t, x[i])).collect(),
            )],
            false,
        )
    };
    let torque = |i: usize| {
        let name = format!("M{}", ["₁", "₂", "₃"][i]);
        panel(
            &format!("Control torque {name} (Kp = I, Kd = 10 I, disturbance 0.01 N·m per axis)"),
            &format!("{name} [N·m]"),
            vec![series(
                &name,
                r.t.iter()
                    .zip(&r.torques)
                    .map(|(t, u)| (*t, u[i]))
                    .collect(),
            )],
            false,
        )
    };
    let mut out: Vec<Panel> = (0..3).map(|i| state(i, "Attitude angle", "rad")).collect();
    out.extend((3..6).map(|i| state(i, "Angular rate", "rad/s")));
    out.extend((0..3).map(torque));
    out
}

pub fn pd_baseline(r: &plants::PdResult, out: &Path) -> Result<()> {
    figures::panels(
        &out.join("pd_baseline"),
        &format!(
            "PD baseline: settled at {} (every state within 2 % of its range of its final value), max |u| = {:.3} N·m",
            r.settled_at
                .map(|t| format!("{t:.1} s"))
                .unwrap_or_else(|| "never".into()),
            r.max_abs_torque
        ),
        "t [s]",
        &pd_panels(r),
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pairs of traces in one panel that lie within 1 % of the panel's range of each other (two
    /// pixels of a 240 px panel) at 95 % of the samples or more: the one drawn later hides the
    /// other but for a glimpse.
    fn hidden(p: &Panel) -> Vec<(String, String)> {
        let ys = p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1));
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
        let mut out = vec![];
        for (i, a) in p.series.iter().enumerate() {
            for b in &p.series[i + 1..] {
                let close = a
                    .points
                    .iter()
                    .zip(&b.points)
                    .filter(|(u, v)| (u.1 - v.1).abs() <= 0.01 * (hi - lo))
                    .count();
                if close as f64 >= 0.95 * a.points.len().min(b.points.len()) as f64 {
                    out.push((a.name.clone(), b.name.clone()));
                }
            }
        }
        out
    }

    #[test]
    fn every_trace_of_the_pd_baseline_is_visible() {
        let r = plants::pd_baseline(&plants::pd_preset(), 1.0, 10.0, 100.0);
        let panels = pd_panels(&r);
        let names: Vec<&str> = panels
            .iter()
            .flat_map(|p| p.series.iter().map(|s| s.name.as_str()))
            .collect();
        assert_eq!(names, ["φ", "θ", "ψ", "ω₁", "ω₂", "ω₃", "M₁", "M₂", "M₃"]);
        for p in &panels {
            assert_eq!(hidden(p), vec![], "{}", p.title);
        }
        // what the panels of three traces hid (φ under ψ, ω₁ under ω₃, the torques under one another): the reason for one a
        // quantity
        let three = |k: usize| Panel {
            series: panels[k..k + 3]
                .iter()
                .flat_map(|p| p.series.clone())
                .collect(),
            ..panels[k].clone()
        };
        assert_eq!(hidden(&three(0)), [("φ".to_string(), "ψ".to_string())]);
        assert_eq!(hidden(&three(3)), [("ω₁".to_string(), "ω₃".to_string())]);
        let torques = hidden(&three(6));
        assert_eq!(torques.len(), 3, "every pair of torques: {torques:?}");
    }
}
