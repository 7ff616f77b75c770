//! The layering rule of `src/lib.rs`: a module uses only modules on lower layers. Every `crate::`
//! path in `src/` is checked against the layer list written in lib.rs's documentation.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Module → layer, from the `layer N: a b c` lines of lib.rs.
fn layers(lib: &str) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for line in lib.lines() {
        let Some(rest) = line.trim_start_matches("//!").trim().strip_prefix("layer ") else {
            continue;
        };
        let (n, mods) = rest.split_once(':').expect("layer N: modules");
        let n: usize = n.trim().parse().expect("layer number");
        for m in mods.split_whitespace() {
            out.insert(m.to_string(), n);
        }
    }
    out
}

/// The top-level modules a source text names through `crate::…` (including `crate::{a, b::c}`).
fn used_modules(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let name: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                out.push(name);
            }
        } else {
            out.push(
                rest.chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect(),
            );
        }
    }
    out
}

/// Items the crate root re-exports, and the module they belong to.
fn root_item(name: &str) -> Option<&'static str> {
    match name {
        "Error" | "Result" | "bail" => Some("error"),
        _ => None,
    }
}

/// (file, its module, the module it uses) for every use of a module on the same or a higher layer.
fn violations(
    files: &[(PathBuf, String)],
    layers: &BTreeMap<String, usize>,
) -> Vec<(PathBuf, String, String)> {
    let mut bad = Vec::new();
    for (path, text) in files {
        let rel = path.strip_prefix("src").unwrap_or(path);
        let first = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let module = first.trim_end_matches(".rs").to_string();
        let Some(&own) = layers.get(&module) else {
            continue;
        };
        for used in used_modules(text) {
            let used = root_item(&used).map_or(used, str::to_string);
            if used == module {
                continue;
            }
            match layers.get(&used) {
                Some(&l) if l < own => {}
                _ => bad.push((path.clone(), module.clone(), used)),
            }
        }
    }
    bad
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_module_imports_its_own_layer_or_a_higher_one() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::env::set_current_dir(root).unwrap();
    let layers = layers(&std::fs::read_to_string("src/lib.rs").unwrap());
    assert!(layers.len() > 10, "lib.rs lists the layers: {layers:?}");
    let mut paths = Vec::new();
    rust_files(Path::new("src"), &mut paths);
    let mut files = Vec::new();
    for p in paths {
        let rel = p.strip_prefix("src").unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        if matches!(&*top, "lib.rs" | "main.rs" | "cli") {
            continue;
        }
        let module = top.trim_end_matches(".rs").to_string();
        assert!(
            layers.contains_key(&module),
            "src/{top} is not on any layer of lib.rs"
        );
        files.push((p.clone(), std::fs::read_to_string(&p).unwrap()));
    }
    let bad = violations(&files, &layers);
    assert!(
        bad.is_empty(),
        "back-imports (module → what it must not use):\n{}",
        bad.iter()
            .map(|(p, m, u)| format!("  {}: {m} uses {u}", p.display()))
            .collect::<Vec<_>>()
            .join("\n")
    );
}

#[test]
fn a_back_import_is_caught() {
    let layers = layers("//! layer 1: error\n//! layer 2: mesh\n//! layer 3: gp register\n");
    let files = vec![
        (
            PathBuf::from("src/mesh/mod.rs"),
            "use crate::error::Result;\nuse crate::{gp::LowRankGp, error};".to_string(),
        ),
        (
            PathBuf::from("src/gp/sum.rs"),
            "use crate::register::x; crate::bail!(\"no\")".to_string(),
        ),
    ];
    let bad = violations(&files, &layers);
    assert_eq!(
        bad.iter()
            .map(|(_, m, u)| (m.as_str(), u.as_str()))
            .collect::<Vec<_>>(),
        [("mesh", "gp"), ("gp", "register")]
    );
}
