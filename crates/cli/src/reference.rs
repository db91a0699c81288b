//! `docs/reference.md`, generated from the clap definitions in `args.rs`, so the command
//! reference has one source. The test fails when the committed file is stale;
//! `RLSCAPE_BLESS=1 cargo test --release -p rlscape --lib reference` rewrites it.

use clap::{Arg, Command};

/// The whole reference: the global options, then every command with its usage and arguments.
pub fn markdown(cli: &Command) -> String {
    // the arguments' value counts and defaults are settled by the build
    let mut cli = cli.clone();
    cli.build();
    let mut s = String::from(
        "# Command reference\n\nGenerated from the command line's definitions (`crates/cli/src/args.rs`); `rlscape COMMAND --help` says the same. The workflows are in [guide.md](guide.md).\n\n",
    );
    let globals: Vec<&Arg> = cli.get_arguments().filter(|a| shown(a)).collect();
    if !globals.is_empty() {
        s.push_str("Options of every command:\n\n");
        globals.iter().for_each(|a| s.push_str(&item(a)));
        s.push('\n');
    }
    for c in cli.get_subcommands() {
        let mut c = c.clone();
        s.push_str(&format!("## rlscape {}\n\n", c.get_name()));
        if let Some(about) = c.get_long_about().or(c.get_about()) {
            s.push_str(&format!("{about}\n\n"));
        }
        let usage = c.render_usage().to_string();
        let usage = usage.trim_start_matches("Usage: ").trim_end();
        s.push_str(&format!("```\n{usage}\n```\n\n"));
        for a in c.get_arguments().filter(|a| shown(a) && !a.is_global_set()) {
            s.push_str(&item(a));
        }
        s.push('\n');
    }
    s
}

fn shown(a: &Arg) -> bool {
    !a.is_hide_set() && !matches!(a.get_id().as_str(), "help" | "version")
}

/// `- `--grid <GRID>` (default 51): points per axis` with its choices.
fn item(a: &Arg) -> String {
    let names = a
        .get_value_names()
        .map(|v| {
            v.iter()
                .map(|n| format!("<{n}>"))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .unwrap_or_else(|| format!("<{}>", a.get_id().as_str().to_uppercase()));
    let takes_value = a.get_num_args().is_some_and(|n| n.takes_values());
    let flag = match a.get_long() {
        Some(l) if takes_value => format!("--{l} {names}"),
        Some(l) => format!("--{l}"),
        None => names,
    };
    let mut line = format!("- `{flag}`");
    let defaults: Vec<String> = a
        .get_default_values()
        .iter()
        .map(|v| v.to_string_lossy().into_owned())
        .collect();
    if !defaults.is_empty() && takes_value {
        line.push_str(&format!(" (default {})", defaults.join(",")));
    }
    if let Some(h) = a.get_long_help().or(a.get_help()) {
        let h = h.to_string().replace('\n', " ");
        line.push_str(&format!(": {h}"));
        if !h.ends_with('.') {
            line.push('.');
        }
    }
    let choices: Vec<String> = a
        .get_possible_values()
        .iter()
        .filter(|p| !p.is_hide_set())
        .map(|p| format!("`{}`", p.get_name()))
        .collect();
    if !choices.is_empty() && a.get_num_args().is_some_and(|n| n.takes_values()) {
        line.push_str(&format!(" One of {}.", choices.join(", ")));
    }
    if !line.ends_with('.') {
        line.push('.');
    }
    line + "\n"
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    #[test]
    fn the_committed_reference_is_the_one_the_definitions_make() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/reference.md");
        let made = super::markdown(&crate::args::Cli::command());
        if std::env::var_os("RLSCAPE_BLESS").is_some() {
            std::fs::write(&path, &made).unwrap();
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == made,
            "docs/reference.md is stale: run `RLSCAPE_BLESS=1 cargo test --release -p rlscape --lib reference` and commit it"
        );
    }
}
