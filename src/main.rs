use clap::Parser;

fn main() {
    let cli = grainsweep::cli::Cli::parse();
    match grainsweep::commands::run(cli) {
        Ok(()) => {}
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            std::process::exit(grainsweep::commands::exit_code(&err));
        }
    }
}
