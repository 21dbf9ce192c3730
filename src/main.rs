//! The `dpmc` command line: parse, dispatch to one subcommand (`cli/`), map errors to exit
//! codes: 0 done, 1 a regression check failed, 2 an error, 130 stopped by a signal (resumable).

use std::process::ExitCode;

use clap::Parser;

mod cli;

fn main() -> ExitCode {
    // Mesa's Vulkan loader complains on every adapter query when XDG_RUNTIME_DIR is unset (as on
    // headless servers); it only needs a writable folder. Set before any thread starts.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
    }
    // A closed pipe (`dpmc check X | head`) ends the process quietly, as for any Unix filter,
    // instead of panicking in println!: restore the default SIGPIPE action Rust overrides.
    #[cfg(unix)]
    // SAFETY: called once at start, before any thread, with a valid signal and the default action.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match cli::dispatch(cli::args::Cli::parse().command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => ExitCode::from(failure.report()),
    }
}
