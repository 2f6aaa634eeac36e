//! `tessera-train`: train, evaluate, export and benchmark Tessera policies (see the
//! trainer's README).

/// burn allocates one tensor per op (megabytes at a full batch); glibc's malloc maps and
/// unmaps each, so a training step spent a fifth of its time in page faults and page
/// zeroing. mimalloc keeps the freed pages for the next op.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    let cli = match tessera_trainer::cli::parse(std::env::args().collect()) {
        Ok(cli) => cli,
        // `--help`, `--version` and usage errors: clap prints them and picks the exit code
        // (0 for help, 2 for a bad flag).
        Err(e) => match e.downcast::<clap::Error>() {
            Ok(usage) => usage.exit(),
            Err(e) => return fail(&e),
        },
    };
    match tessera_trainer::cli::execute(cli) {
        Ok(text) => {
            print!("{text}");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => fail(&e),
    }
}

/// Prints `error: …` with its causes on one line and exits with 1.
fn fail(e: &anyhow::Error) -> std::process::ExitCode {
    eprintln!("error: {e:#}");
    std::process::ExitCode::FAILURE
}
