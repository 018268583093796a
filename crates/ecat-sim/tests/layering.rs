//! The crate's modules use only modules before them in the dependency order lib.rs documents, so
//! no two folders import each other. Read from the `use` lines (and any other `crate::` path) of
//! every source file, unit tests included.

use std::collections::BTreeSet;
use std::fs;
use std::path::Path;

/// The order of lib.rs, lowest first.
const ORDER: [&str; 21] = [
    "error",
    "clock",
    "world",
    "app",
    "esc",
    "coe",
    "layout",
    "testkit",
    "drive",
    "ft",
    "describe",
    "esi",
    "arm",
    "subdevice",
    "fault",
    "testdev",
    "bus",
    "config",
    "pcap",
    "link",
    "server",
];

/// Every `.rs` file under `dir`, with the top-level module it belongs to.
fn sources(dir: &Path, module: Option<&str>, out: &mut Vec<(String, String)>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        let module = module.map_or(name.clone(), str::to_owned);
        if path.is_dir() {
            sources(&path, Some(&module), out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push((module, fs::read_to_string(&path).unwrap()));
        }
    }
}

/// The top-level modules `text` names as `crate::x`, comments left out.
fn uses(text: &str) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    for line in text.lines().filter(|l| !l.trim_start().starts_with("//")) {
        for (i, _) in line.match_indices("crate::") {
            let rest = &line[i + "crate::".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '_')
                .collect();
            if !name.is_empty() {
                found.insert(name);
            }
        }
    }
    found
}

#[test]
fn every_module_uses_only_the_modules_below_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, None, &mut files);
    let rank = |m: &str| ORDER.iter().position(|o| *o == m);
    let mut seen = BTreeSet::new();
    for (module, text) in &files {
        if module == "lib" || module == "bin" {
            continue;
        }
        let at = rank(module).unwrap_or_else(|| panic!("module {module} is not in ORDER"));
        seen.insert(module.clone());
        for used in uses(text) {
            if used == *module {
                continue;
            }
            let below = rank(&used).unwrap_or_else(|| panic!("{module} uses unknown {used}"));
            assert!(
                below < at,
                "{module} uses {used}, which comes after it in the dependency order"
            );
        }
    }
    assert_eq!(seen.len(), ORDER.len(), "every module in ORDER exists");
}
