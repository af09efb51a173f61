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
    // The whole command runs on a worker of rayon's pool (its size from RAYON_NUM_THREADS, else
    // the number of cores). From there every parallel loop is a fork-join the calling thread
    // takes part in; from the main thread each one would instead be handed to the pool while
    // main sleeps, waking two threads per loop (thousands of loops per second in a run).
    let pool = match rayon::ThreadPoolBuilder::new().build() {
        Ok(pool) => pool,
        Err(e) => {
            eprintln!("error: cannot start the thread pool: {e}");
            std::process::exit(2);
        }
    };
    let code = match pool.install(cli::main) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            2
        }
    };
    std::process::exit(code);
}
