//! The fixed metric columns every training run logs, one row per iteration
//! (documented in the crate README).

/// One iteration's metrics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics {
    /// Environment steps so far (steps × environments; agents are not counted).
    pub global_step: u64,
    /// Mean undiscounted return of the episodes that finished this iteration.
    pub episodic_return: Option<f64>,
    /// Mean RSSI (dBm) of the episodes that finished this iteration (reflector world).
    pub mean_rssi_dbm: Option<f64>,
    /// Environment steps per second of wall time since the run started.
    pub sps: f64,
    /// Learning rate used in this iteration's updates.
    pub learning_rate: f64,
    /// Clipped surrogate of the last minibatch (mean over agents).
    pub policy_loss: f64,
    /// Value loss of the last minibatch.
    pub value_loss: f64,
    /// Policy entropy of the last minibatch (mean over agents).
    pub entropy: f64,
    /// `mean((r − 1) − log r)` of the last minibatch (mean over agents).
    pub approx_kl: f64,
    /// Fraction of clipped ratios over all minibatches of the iteration.
    pub clipfrac: f64,
    /// `1 − Var(R − V) / Var(R)` over the iteration's batch.
    pub explained_variance: f64,
}

impl Metrics {
    /// The column names, in [`csv_row`](Self::csv_row) order.
    pub const COLUMNS: [&'static str; 11] = [
        "global_step",
        "episodic_return",
        "mean_rssi_dbm",
        "sps",
        "learning_rate",
        "policy_loss",
        "value_loss",
        "entropy",
        "approx_kl",
        "clipfrac",
        "explained_variance",
    ];

    /// The comma-separated header line.
    pub fn csv_header() -> String {
        Self::COLUMNS.join(",")
    }

    /// The comma-separated values; a missing value is an empty field.
    pub fn csv_row(&self) -> String {
        let opt = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
        [
            self.global_step.to_string(),
            opt(self.episodic_return),
            opt(self.mean_rssi_dbm),
            self.sps.to_string(),
            self.learning_rate.to_string(),
            self.policy_loss.to_string(),
            self.value_loss.to_string(),
            self.entropy.to_string(),
            self.approx_kl.to_string(),
            self.clipfrac.to_string(),
            self.explained_variance.to_string(),
        ]
        .join(",")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_matches_header_and_leaves_missing_values_empty() {
        let m = Metrics {
            global_step: 400,
            episodic_return: Some(-1.5),
            mean_rssi_dbm: None,
            sps: 100.0,
            learning_rate: 2e-4,
            policy_loss: 0.25,
            value_loss: 3.0,
            entropy: 4.0,
            approx_kl: 0.5,
            clipfrac: 0.125,
            explained_variance: 0.75,
        };
        assert_eq!(Metrics::csv_header().split(',').count(), m.csv_row().split(',').count());
        assert_eq!(m.csv_row(), "400,-1.5,,100,0.0002,0.25,3,4,0.5,0.125,0.75");
    }
}
