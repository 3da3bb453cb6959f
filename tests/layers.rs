//! The module layers of `src/`, checked from the source: every `crate::` path outside comments
//! and test modules names a module of the same layer or a lower one, and no two top-level
//! modules import each other (directly or around a loop). The list is the data flow of
//! `lib.rs`, bottom to top; a new module must be placed in it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Bottom to top. A module may import its own layer and every layer below it.
const LAYERS: &[&[&str]] = &[
    &["arrow", "hash", "io", "lock", "cancel"], // files and foundations, no domain knowledge
    &["model"],                                 // the seed's equations
    &["integrate"],                             // one step of a model
    &["ensemble"],                              // realizations, streams, reductions, options, the sequential rule
    &["linear"],                                // exact benchmarks
    &["detect"],                                // moments, WPI, averaged dynamics
    &["boundary"],                              // curvature sign changes located along a line
    &["grid", "shard"],                         // axes and their product; shard layout
    &["sweep_spec"],                            // the TOML and its resolved plan
    &["results"],                               // the results directory: paths, schema, state, spec copy
    &["evaluate"],                              // one point's row, whatever the method (the Monte Carlo point)
    &["execute"],                               // the executor: shards, checkpoints, guards, progress
    &["slurm", "merge"],                        // batch scripts; shards joined into maps
    &["prune"],                                 // staged strategies and their one driver
    &["status", "plot", "report"],              // views of a results directory
    &["cli"],                                   // clap definitions
    &["commands"],                              // the CLI's commands
];

fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The top-level module a file of `src/` belongs to (`None` for lib.rs and main.rs).
fn module_of(src: &Path, file: &Path) -> Option<String> {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    match first.strip_suffix(".rs") {
        Some("lib" | "main") => None,
        Some(m) => Some(m.to_string()),
        None => Some(first),
    }
}

/// The top-level modules a file's code (not its comments or test modules) names.
fn imports(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let code = line.trim_start();
        let next = lines.get(i + 1).map_or("", |l| l.trim_start());
        if code.starts_with("#[cfg(test)]") && next.starts_with("mod ") {
            break; // test modules sit at the end of a file and may reach up
        }
        if code.starts_with("//") {
            continue;
        }
        let code = code.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(at) = rest.find("crate::") {
            rest = &rest[at + "crate::".len()..];
            let name: String = rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            if !name.is_empty() {
                out.insert(name);
            }
        }
    }
    out
}

#[test]
fn every_import_goes_down_the_layers_and_no_modules_import_each_other() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    sources(&src, &mut files);
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut upward = Vec::new();
    for file in &files {
        let Some(module) = module_of(&src, file) else { continue };
        // A file of tests beside its module (`tests.rs`) may use anything.
        if file.file_name().is_some_and(|n| n == "tests.rs") {
            continue;
        }
        let own = layer(&module).unwrap_or_else(|| panic!("src/{module} is in no layer of tests/layers.rs"));
        for target in imports(&std::fs::read_to_string(file).unwrap()) {
            if target == module {
                continue;
            }
            let Some(theirs) = layer(&target) else { continue };
            if theirs > own {
                upward.push(format!("{} ({module}, layer {own}) imports {target} (layer {theirs})", file.display()));
            }
            graph.entry(module.clone()).or_default().insert(target);
        }
    }
    assert!(upward.is_empty(), "upward imports:\n{}", upward.join("\n"));
    // Within a layer imports may go either way; around a loop they may not.
    for start in graph.keys() {
        let mut stack: Vec<(String, Vec<String>)> = vec![(start.clone(), vec![start.clone()])];
        let mut seen = BTreeSet::new();
        while let Some((at, path)) = stack.pop() {
            for next in graph.get(&at).into_iter().flatten() {
                assert!(next != start, "import cycle: {} -> {start}", path.join(" -> "));
                if seen.insert(next.clone()) {
                    let mut p = path.clone();
                    p.push(next.clone());
                    stack.push((next.clone(), p));
                }
            }
        }
    }
}

#[test]
fn the_checker_sees_code_and_skips_comments_and_tests() {
    let text = "use crate::model::Sde;\n// crate::sweep in a comment\nlet x = crate::grid::f(); // crate::plot\n#[cfg(test)]\nmod tests { use crate::commands; }\n";
    let found: Vec<String> = imports(text).into_iter().collect();
    assert_eq!(found, vec!["grid".to_string(), "model".to_string()]);
}
