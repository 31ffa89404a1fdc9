//! The `sharpy` command: runs, checks and draws pipeline graphs, lists node kinds, and gives the
//! hand model and the synthetic data a command-line face.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
