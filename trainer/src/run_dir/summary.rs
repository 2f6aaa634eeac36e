//! `eval/eval.json`: one [`EvalSummary`] per (method, seed) evaluation, written by `eval`
//! and read by `report`.

use serde::{Deserialize, Deserializer, Serialize};
use tessera_firmware_sim::control_loop::RunResult;
use tessera_firmware_sim::world::Origin;

/// The `boot` of a trainer evaluation's summary.
pub const TRAINER_BOOT: &str = "trainer evaluation";

/// One evaluation's summary: the simulator's summary keys
/// (`tessera_firmware_sim::report::run_report::summary_json`, checked by a test) plus
/// `seed` and `fix_tracking_gain`.
///
/// The fields are in alphabetical order, the order `eval.json` has always had (it was
/// written from a `serde_json` map). A non-finite number is written as `null` and read
/// back as NaN; every key but `method`, `mean_rssi_dbm` and `std_rssi_dbm` may be missing
/// when read (its default then).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    /// Fraction of ticks in which every user was served (`None`: no tick).
    #[serde(default)]
    pub all_users_served_fraction: Option<f64>,
    /// (tick, tile) pairs outside the angle limits (or without a command).
    #[serde(default)]
    pub angle_violations: u64,
    /// How the device booted (`"trainer evaluation"` for `eval`).
    #[serde(default)]
    pub boot: String,
    /// The flash slot booted from (`None` for `eval`).
    #[serde(default)]
    pub boot_slot: Option<usize>,
    /// The device's fix-tracking gain (`tessera_shared::tracking::gain_for`, widened from
    /// `f32` as it always was).
    #[serde(default)]
    pub fix_tracking_gain: f64,
    /// (tick, segment) pairs whose focal point was outside its feasible box.
    #[serde(default)]
    pub focal_violations: u64,
    /// Where the room as built came from (`Origin::to_json`; the ideal room when missing).
    #[serde(default = "ideal_room")]
    pub installation: serde_json::Value,
    /// Mean RSSI over ticks and users, dBm.
    #[serde(deserialize_with = "nan_if_null")]
    pub mean_rssi_dbm: f64,
    /// The method's name.
    pub method: String,
    /// Each user's mean RSSI over the ticks, dBm.
    #[serde(default, deserialize_with = "nans_if_null")]
    pub per_user_mean_rssi_dbm: Vec<f64>,
    /// The evaluation seed.
    #[serde(default)]
    pub seed: u64,
    /// Standard deviation of the RSSI over ticks and users, dB.
    #[serde(deserialize_with = "nan_if_null")]
    pub std_rssi_dbm: f64,
    /// Ticks run.
    #[serde(default)]
    pub ticks: usize,
}

impl EvalSummary {
    /// The summary of `result`, a trainer evaluation at `seed` with fix-tracking gain
    /// `fix_tracking_gain`.
    pub fn new(result: &RunResult, seed: u64, fix_tracking_gain: f32) -> EvalSummary {
        let (mean, std) = result.mean_std_dbm();
        EvalSummary {
            all_users_served_fraction: result.all_users_served_fraction(),
            angle_violations: result.violations.angle,
            boot: TRAINER_BOOT.to_string(),
            boot_slot: None,
            fix_tracking_gain: f64::from(fix_tracking_gain),
            focal_violations: result.violations.focal,
            installation: ideal_room(),
            mean_rssi_dbm: mean,
            method: result.method.clone(),
            per_user_mean_rssi_dbm: result.per_user_mean_dbm(),
            seed,
            std_rssi_dbm: std,
            ticks: result.ticks.len(),
        }
    }
}

impl EvalSummary {
    /// The same summary of an evaluation in the room as built from `origin`.
    pub fn in_room(self, origin: &Origin) -> EvalSummary {
        EvalSummary { installation: origin.to_json(), ..self }
    }
}

/// The installation of the ideal room, as summaries name it.
fn ideal_room() -> serde_json::Value {
    Origin::IDEAL.to_json()
}

/// An `f64` written as `null` (non-finite) reads back as NaN.
fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// [`nan_if_null`] for each element of a list.
fn nans_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    let values = Vec::<Option<f64>>::deserialize(d)?;
    Ok(values.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

#[cfg(test)]
mod tests {
    use tessera_firmware_sim::control_loop::{RunConfig, run};
    use tessera_firmware_sim::report::run_report::summary_json;
    use tessera_firmware_sim::rt::{TileModel, TracerOptions, World};

    use super::*;

    #[test]
    fn the_summary_has_the_simulators_keys_and_values_and_reads_back() {
        let scenario = tessera_shared::Scenario::preset_named("conference-2ue").unwrap();
        let world =
            World::new(&scenario, TracerOptions::with_tile_model(TileModel::GeometricOptics))
                .unwrap();
        let (mut commander, _) = tessera_firmware_sim::control_loop::commander_for(
            tessera_firmware_sim::control_loop::Method::Static,
            &scenario,
            None,
            None,
        );
        let mut cfg = RunConfig::evaluation(&world, 3);
        cfg.ticks = 5;
        let result = run(&world, commander.as_mut(), &cfg).unwrap();
        let summary = EvalSummary::new(&result, 3, 0.3);
        let mut expected = summary_json(&result, None, TRAINER_BOOT, &Origin::IDEAL);
        expected["seed"] = 3.into();
        expected["fix_tracking_gain"] = 0.3f32.into();
        assert_eq!(serde_json::to_value(&summary).unwrap(), expected);
        // Byte for byte as the map it replaced, and read back.
        let text = serde_json::to_string_pretty(&[&summary]).unwrap();
        assert_eq!(text, serde_json::to_string_pretty(&serde_json::json!([expected])).unwrap());
        assert_eq!(serde_json::from_str::<Vec<EvalSummary>>(&text).unwrap(), [summary]);
        // `null` (NaN) reads as NaN; the three keys the report needs are required.
        let nan: EvalSummary = serde_json::from_str(
            r#"{"method": "none", "mean_rssi_dbm": null, "std_rssi_dbm": 1.0}"#,
        )
        .unwrap();
        assert!(nan.mean_rssi_dbm.is_nan());
        let err =
            serde_json::from_str::<EvalSummary>(r#"{"method": "none", "mean_rssi_dbm": 1.0}"#)
                .unwrap_err();
        assert!(err.to_string().contains("std_rssi_dbm"), "{err}");
    }
}
