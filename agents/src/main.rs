//! The `same` binary: parse the command line and run it.

fn main() -> std::process::ExitCode {
    same_agents::cli::main()
}
