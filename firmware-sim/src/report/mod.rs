//! Reports: figures, tables, CSV and JSON. No physics here.

pub mod font;
pub mod radio_map;
pub mod readme;
pub mod rssi_plot;
pub mod run_report;
