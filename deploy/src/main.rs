//! etna-deploy: starts, watches and stops the process graph; in-process scenario runs.

fn main() -> std::process::ExitCode {
    etna_deploy::cli::main()
}
