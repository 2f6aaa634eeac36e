//! A run's outputs in plain formats: the per-tick CSV, the summary JSON and the
//! comparison table printed to the terminal.

use core::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use serde_json::{Value, json};

use crate::control_loop::RunResult;
use crate::world::Origin;

/// The summary of one run (keys `method`, `mean_rssi_dbm`, `std_rssi_dbm`,
/// `per_user_mean_rssi_dbm`, `all_users_served_fraction` (null without an allocation),
/// `angle_violations`, `focal_violations`, `boot_slot`, plus `ticks`, `boot`, a
/// sentence on how the controller came up, and `installation`, where the room as built
/// came from: [`Origin::to_json`]).
pub fn summary_json(
    result: &RunResult,
    boot_slot: Option<usize>,
    boot: &str,
    installation: &Origin,
) -> Value {
    let (mean, std) = result.mean_std_dbm();
    json!({
        "method": result.method,
        "mean_rssi_dbm": mean,
        "std_rssi_dbm": std,
        "per_user_mean_rssi_dbm": result.per_user_mean_dbm(),
        "all_users_served_fraction": result.all_users_served_fraction(),
        "angle_violations": result.violations.angle,
        "focal_violations": result.violations.focal,
        "boot_slot": boot_slot,
        "boot": boot,
        "ticks": result.ticks.len(),
        "installation": installation.to_json(),
    })
}

/// Writes one row per tick: `tick`, per user `x_k,y_k,rssi_k_dbm`, `mean_rssi_dbm`,
/// the allocation as `b0 b1 …`, per segment `fx_l,fy_l,fz_l` (empty when the method
/// has no focal points).
pub fn write_ticks_csv(path: &Path, result: &RunResult) -> anyhow::Result<()> {
    let users = result.ticks.first().map_or(0, |t| t.users.len());
    let segments = result.ticks.iter().map(|t| t.focal_points.len()).max().unwrap_or(0);
    let mut out = String::from("tick");
    for k in 0..users {
        let _ = write!(out, ",x_{k},y_{k},rssi_{k}_dbm");
    }
    out.push_str(",mean_rssi_dbm,allocation");
    for l in 0..segments {
        let _ = write!(out, ",fx_{l},fy_{l},fz_{l}");
    }
    out.push('\n');
    for t in &result.ticks {
        let _ = write!(out, "{}", t.tick);
        for (u, r) in t.users.iter().zip(&t.rssi_dbm) {
            let _ = write!(out, ",{:.3},{:.3},{:.3}", u.x, u.y, r);
        }
        let mean = t.rssi_dbm.iter().sum::<f64>() / t.rssi_dbm.len().max(1) as f64;
        let b: Vec<String> = t.allocation.iter().map(|b| b.to_string()).collect();
        let _ = write!(out, ",{mean:.3},{}", b.join(" "));
        for l in 0..segments {
            match t.focal_points.get(l) {
                Some(f) => {
                    let _ = write!(out, ",{:.3},{:.3},{:.3}", f.x, f.y, f.z);
                }
                None => out.push_str(",,,"),
            }
        }
        out.push('\n');
    }
    std::fs::write(path, out).with_context(|| format!("cannot write {}", path.display()))
}

/// A fixed-width table, one row per run: method, mean ± std, per-user means,
/// violations.
pub fn comparison_table(results: &[&RunResult]) -> String {
    let users = results.iter().map(|r| r.per_user_mean_dbm().len()).max().unwrap_or(0);
    let width = results.iter().map(|r| r.method.chars().count()).fold(12, usize::max);
    let mut out = format!("{:<width$} {:>19}", "method", "RSSI dBm mean ± std");
    for k in 0..users {
        let _ = write!(out, " {:>9}", format!("user {k}"));
    }
    out.push_str("  violations\n");
    for r in results {
        let (mean, std) = r.mean_std_dbm();
        let _ = write!(out, "{:<width$} {:>19}", r.method, format!("{mean:.2} ± {std:.2}"));
        for m in r.per_user_mean_dbm() {
            let _ = write!(out, " {m:>9.2}");
        }
        let _ = writeln!(out, "  {}", r.violations.angle + r.violations.focal);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control_loop::{TickRecord, Violations};
    use tessera_shared::Vec3;

    fn result() -> RunResult {
        let tick = |t: u32, a: f64, b: f64| TickRecord {
            tick: t,
            users: vec![Vec3::new(1.0, 2.0, 1.5), Vec3::new(-1.0, 0.5, 1.5)],
            rssi_dbm: vec![a, b],
            allocation: vec![0, 1, 1, 0],
            focal_points: vec![Vec3::new(0.5, 0.25, 1.5); 4],
        };
        RunResult {
            method: "heuristic".into(),
            ticks: vec![tick(0, -60.0, -70.0), tick(1, -62.0, -68.0)],
            violations: Violations::default(),
            final_angles: None,
        }
    }

    #[test]
    fn summary_has_the_documented_keys_and_values() {
        let s = summary_json(&result(), Some(1), "policy from slot 1", &Origin::IDEAL);
        assert_eq!(s["method"], "heuristic");
        assert_eq!(s["mean_rssi_dbm"], -65.0);
        assert!((s["std_rssi_dbm"].as_f64().unwrap() - (17.0f64).sqrt()).abs() < 1e-12);
        assert_eq!(s["per_user_mean_rssi_dbm"], json!([-61.0, -69.0]));
        assert_eq!(
            (s["angle_violations"].clone(), s["focal_violations"].clone()),
            (json!(0), json!(0))
        );
        assert_eq!(s["boot_slot"], 1);
    }

    #[test]
    fn csv_has_a_header_and_one_row_per_tick() {
        let path = std::env::temp_dir().join(format!("tessera-ticks-{}.csv", std::process::id()));
        write_ticks_csv(&path, &result()).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert!(lines[0].starts_with(
            "tick,x_0,y_0,rssi_0_dbm,x_1,y_1,rssi_1_dbm,mean_rssi_dbm,allocation,fx_0"
        ));
        assert_eq!(lines[1].split(',').count(), lines[0].split(',').count());
        assert!(
            lines[1]
                .starts_with("0,1.000,2.000,-60.000,-1.000,0.500,-70.000,-65.000,0 1 1 0,0.500")
        );
    }

    #[test]
    fn table_lists_every_method() {
        let r = result();
        let t = comparison_table(&[&r, &r]);
        assert_eq!(t.lines().count(), 3);
        assert!(t.contains("-65.00 ± 4.12"), "{t}");
    }

    #[test]
    fn table_columns_stay_aligned_with_long_method_names() {
        let (short, long) =
            (result(), RunResult { method: "oracle-allocation".into(), ..result() });
        let t = comparison_table(&[&short, &long]);
        let lines: Vec<&str> = t.lines().collect();
        let at = |line: &str, s: &str| line[..line.find(s).unwrap()].chars().count();
        assert_eq!(at(lines[1], "-65.00"), at(lines[2], "-65.00"), "{t}");
        assert_eq!(at(lines[0], "user 0"), at(lines[2], "-61.00"), "{t}");
    }
}
