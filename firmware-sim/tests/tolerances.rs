//! The committed loss study (`docs/TOLERANCES.md`, its figures, README's `tolerances`
//! block) is what `cargo sim tolerances` writes from `docs/tolerances.json`, and that file's
//! cells are what the world computes today.

use std::path::{Path, PathBuf};

use tessera_firmware_sim::report::readme::check_blocks;
use tessera_firmware_sim::tolerance_study::{
    CELLS_FILE, COMMAND, Cells, SCENARIOS, figure_name, figure_svg, readme_block, recompute, render,
};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn committed() -> Cells {
    let cells = Cells::load(&repo().join("docs").join(CELLS_FILE)).unwrap();
    assert!(!cells.cells.is_empty(), "docs/{CELLS_FILE} holds the study");
    cells
}

#[test]
fn the_committed_study_is_what_the_command_renders() {
    let cells = committed();
    let docs = repo().join("docs");
    let read = |name: &str| std::fs::read_to_string(docs.join(name)).unwrap();
    assert!(
        read("TOLERANCES.md") == render(&cells),
        "docs/TOLERANCES.md is stale: run `{COMMAND}`"
    );
    for scenario in SCENARIOS {
        let name = figure_name(scenario);
        assert!(
            read(&name) == figure_svg(&cells, scenario).unwrap(),
            "docs/{name} is stale: run `{COMMAND}`"
        );
    }
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    check_blocks(&readme, &[readme_block(&cells)]).unwrap();
}

#[test]
fn committed_cells_are_what_the_world_computes_today() {
    let cells = committed();
    // One ideal cell and one hobby cell of each room, where the study has them.
    let mut checked = 0;
    for scenario in SCENARIOS {
        for error in ["ideal", "hobby"] {
            let Some(cell) = cells
                .cells
                .iter()
                .find(|c| c.scenario == scenario && c.error == error && c.method == "heuristic")
            else {
                continue;
            };
            let again = recompute(cell).unwrap();
            assert_eq!(again.mean_rssi_dbm.to_bits(), cell.mean_rssi_dbm.to_bits(), "{cell:?}");
            checked += 1;
        }
    }
    assert!(checked >= 2, "the study holds the ideal and hobby heuristic cells");
}
