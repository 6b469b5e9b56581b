use clap::Parser;

fn main() {
    let cli = grainsweep::cli::Cli::parse();
    match grainsweep::app::run(cli) {
        Ok(()) => {}
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            std::process::exit(grainsweep::app::exit_code(&err));
        }
    }
}
