//! `cargo run -p rampguard-report --example render -- DIR`: redraws the run, campaign or design
//! report found in DIR and prints the files written.

fn main() {
    let Some(dir) = std::env::args_os().nth(1) else {
        eprintln!("usage: render DIR");
        std::process::exit(2);
    };
    match rampguard_report::render_dir(std::path::Path::new(&dir)) {
        Ok(r) => {
            for f in r.files() {
                println!("{}", f.display());
            }
            for (n, why) in r.skipped {
                println!("skipped {n}: {why}");
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
