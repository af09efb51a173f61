//! The `slidewave` command: parses, calls the library, reports.

mod bench;
mod cli;

fn main() {
    // Die quietly on a closed pipe (`slidewave compare ... | head`), as Unix tools do, rather
    // than panic inside println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let code = match cli::main() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            2
        }
    };
    std::process::exit(code);
}
