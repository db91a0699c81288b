//! The `rlscape` binary: the command line of the library beside it (`lib.rs`), on this
//! process's arguments.

use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(rlscape_cli::main_with(std::env::args_os()))
}
