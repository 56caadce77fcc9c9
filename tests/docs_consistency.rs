//! The docs against the code they describe: every registered scheme (and nothing else) in the beam-command schema's and the README's scheme lists, and every `uavbeam gs` override flag named in the header of the built-in `config/default.toml`.
use clap::Args;

fn read(path: &str) -> String {
    std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The backquoted names in `text`.
fn quoted(text: &str) -> Vec<String> {
    text.split('`').skip(1).step_by(2).map(str::to_string).collect()
}

#[test]
fn the_scheme_lists_in_the_docs_are_the_registry() {
    let registry: Vec<String> = uavbeam_core::schemes::names().map(str::to_string).collect();
    let doc = read("docs/beam-command.md");
    let row = doc.lines().find(|l| l.starts_with("| `scheme` | string |")).expect("the beam line's scheme row");
    let mut listed = quoted(row.trim_start_matches("| `scheme` | string |"));
    listed.sort();
    let mut want = registry.clone();
    want.sort();
    assert_eq!(listed, want, "docs/beam-command.md's scheme list");
    let readme = read("README.md");
    let para = readme.split("Schemes (`--scheme`):").nth(1).expect("README's scheme paragraph");
    let para = &para[..para.find("\n\n").unwrap_or(para.len())];
    for name in &registry {
        assert!(para.contains(&format!("`{name}`")), "README's scheme list lacks {name}");
    }
}

#[test]
fn the_default_configs_header_names_every_override_flag() {
    let header: String = read("config/default.toml").lines().take_while(|l| !l.starts_with('[')).collect::<Vec<_>>().join("\n");
    let cmd = uavbeam_station::config::GsArgs::augment_args(clap::Command::new("gs"));
    let flags: Vec<String> = cmd.get_arguments().filter_map(|a| a.get_long()).filter(|l| *l != "config").map(|l| format!("--{l}")).collect();
    assert!(flags.len() >= 10, "{flags:?}");
    let missing: Vec<&String> = flags.iter().filter(|f| !header.split(|c: char| !(c.is_alphanumeric() || c == '-')).any(|w| w == f.as_str())).collect();
    assert!(missing.is_empty(), "config/default.toml's header does not name {missing:?}");
}
