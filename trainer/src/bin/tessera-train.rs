//! `tessera-train`: train, evaluate, export and benchmark Tessera policies (see the
//! trainer's README).

fn main() -> anyhow::Result<()> {
    let cli = tessera_trainer::cli::parse(std::env::args().collect())?;
    print!("{}", tessera_trainer::cli::execute(cli)?);
    Ok(())
}
