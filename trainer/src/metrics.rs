//! The fixed metric columns every training run logs, one row per iteration
//! (documented in the crate README): written by [`Metrics::csv_row`] under
//! [`Metrics::csv_header`], read back by name ([`Column`], [`MetricsCsv`]).

use core::str::FromStr;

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
    /// Wall seconds of this iteration's rollout (policy samples, critic values, env steps).
    pub rollout_s: f64,
    /// Wall seconds of this iteration's advantages and gradient steps.
    pub update_s: f64,
}

impl Metrics {
    /// The column names, in [`csv_row`](Self::csv_row) order.
    pub const COLUMNS: [&'static str; 13] = [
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
        "rollout_s",
        "update_s",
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
            self.rollout_s.to_string(),
            self.update_s.to_string(),
        ]
        .join(",")
    }
}

/// A column of `metrics.csv` that is read back, named by [`Metrics::COLUMNS`] (the
/// variant's discriminant is the name's position there).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Column {
    /// `global_step`.
    GlobalStep,
    /// `episodic_return`.
    EpisodicReturn,
    /// `mean_rssi_dbm`.
    MeanRssiDbm,
}

impl Column {
    /// The column's name in the header.
    pub fn name(self) -> &'static str {
        Metrics::COLUMNS[self as usize]
    }
}

/// A `metrics.csv` text read back: the header's names locate the columns, so a reader
/// never depends on a column's position.
pub struct MetricsCsv<'a> {
    header: Vec<&'a str>,
    lines: core::str::Lines<'a>,
}

impl<'a> MetricsCsv<'a> {
    /// The rows of `text` (its first line is the header; an empty text has no rows).
    pub fn parse(text: &'a str) -> MetricsCsv<'a> {
        let mut lines = text.lines();
        let header = lines.next().map(|h| h.split(',').collect()).unwrap_or_default();
        MetricsCsv { header, lines }
    }

    /// The header line as written.
    pub fn header_line(&self) -> String {
        self.header.join(",")
    }

    /// The header a resumed run writes above these rows: the current one when this file's
    /// columns are its first ones (a run from before columns were added at the end; its
    /// rows leave them empty), else this file's own.
    pub fn resumed_header(&self) -> String {
        let (current, own) = (Metrics::csv_header(), self.header_line());
        if Metrics::COLUMNS.starts_with(&self.header) { current } else { own }
    }

    /// The rows after the header, in file order.
    pub fn rows(self) -> impl Iterator<Item = MetricsRow<'a>> {
        let header = self.header;
        let column = Metrics::COLUMNS.map(|name| header.iter().position(|h| *h == name));
        self.lines.map(move |line| MetricsRow { line, column })
    }
}

/// One row of a [`MetricsCsv`].
pub struct MetricsRow<'a> {
    line: &'a str,
    /// Where each of [`Metrics::COLUMNS`] is in the row (`None`: not in the header).
    column: [Option<usize>; Metrics::COLUMNS.len()],
}

impl<'a> MetricsRow<'a> {
    /// The row as written.
    pub fn line(&self) -> &'a str {
        self.line
    }

    /// `column`'s value (`None` when the column or the field is missing, empty or does not
    /// parse as a `T`).
    pub fn get<T: FromStr>(&self, column: Column) -> Option<T> {
        let i = self.column[column as usize]?;
        self.line.split(',').nth(i)?.parse().ok()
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
            rollout_s: 0.5,
            update_s: 2.0,
        };
        assert_eq!(Metrics::csv_header().split(',').count(), m.csv_row().split(',').count());
        assert_eq!(m.csv_row(), "400,-1.5,,100,0.0002,0.25,3,4,0.5,0.125,0.75,0.5,2");
    }

    #[test]
    fn rows_are_read_back_by_column_name() {
        let m = Metrics {
            global_step: 400,
            episodic_return: None,
            mean_rssi_dbm: Some(-70.5),
            sps: 1.0,
            learning_rate: 2e-4,
            policy_loss: 0.0,
            value_loss: 0.0,
            entropy: 0.0,
            approx_kl: 0.0,
            clipfrac: 0.0,
            explained_variance: 0.0,
            rollout_s: 0.0,
            update_s: 0.0,
        };
        let text = format!("{}\n{}\n", Metrics::csv_header(), m.csv_row());
        let csv = MetricsCsv::parse(&text);
        assert_eq!(csv.header_line(), Metrics::csv_header());
        let rows: Vec<MetricsRow<'_>> = csv.rows().collect();
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0].get::<u64>(Column::GlobalStep), Some(400));
        assert_eq!(rows[0].get::<f64>(Column::EpisodicReturn), None);
        assert_eq!(rows[0].get::<f64>(Column::MeanRssiDbm), Some(-70.5));
        assert_eq!(rows[0].line(), m.csv_row());
        // Another column order (or a subset) is read by name.
        let csv = MetricsCsv::parse("mean_rssi_dbm,global_step\n-60,8\n");
        let row = csv.rows().next().unwrap();
        assert_eq!(
            (row.get::<u64>(Column::GlobalStep), row.get::<f64>(Column::EpisodicReturn)),
            (Some(8), None)
        );
    }

    #[test]
    fn a_run_from_before_the_timing_columns_resumes_under_the_current_header() {
        let old = "global_step,episodic_return,mean_rssi_dbm,sps,learning_rate,policy_loss,\
                   value_loss,entropy,approx_kl,clipfrac,explained_variance\n400,-1.5,,100,\
                   0.0002,0.25,3,4,0.5,0.125,0.75\n";
        let csv = MetricsCsv::parse(old);
        assert_eq!(csv.resumed_header(), Metrics::csv_header());
        // Read under the new header, the old row keeps its values and has no timings.
        let text = format!("{}\n{}", csv.resumed_header(), old.lines().nth(1).unwrap());
        let row = MetricsCsv::parse(&text).rows().next().unwrap();
        assert_eq!(row.get::<f64>(Column::EpisodicReturn), Some(-1.5));
        // A file with other columns keeps its own header.
        let other = MetricsCsv::parse("mean_rssi_dbm,global_step\n-60,8\n");
        assert_eq!(other.resumed_header(), "mean_rssi_dbm,global_step");
    }
}
