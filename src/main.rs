//! The `heapseg` command line. Thin: parse, call the library, print errors with
//! their cause chain. Exit code 2 for bad input, 1 for a failure while running
//! (or a verification that found a difference), 3 for a verification left undecided.

fn main() -> std::process::ExitCode {
    heapseg::cli::main()
}
