//! The `orchard` command line: a thin layer over the library.
#![deny(missing_docs)]
#![deny(unsafe_code)]

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
