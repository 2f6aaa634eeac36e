//! `tessera-train`: train, evaluate, export and benchmark Tessera policies (see the
//! trainer's README).

fn main() -> anyhow::Result<()> {
    let cli = match tessera_trainer::cli::parse(std::env::args().collect()) {
        Ok(cli) => cli,
        // `--help`, `--version` and usage errors: clap prints them and picks the exit code
        // (0 for help, 2 for a bad flag).
        Err(e) => match e.downcast::<clap::Error>() {
            Ok(usage) => usage.exit(),
            Err(e) => return Err(e),
        },
    };
    print!("{}", tessera_trainer::cli::execute(cli)?);
    Ok(())
}
