//! The house stays readable: no import circles between the library's modules, the GPU path takes
//! nothing from the CPU mirrors, and the library without its default features pulls in neither
//! the viewer's nor the report's crates.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Module path (`render::cone_march`) of a file under src/.
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .filter(|p| p != "mod")
        .collect();
    parts.join("::")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Every `crate::a::b` a file names (in `use` lines and inline paths, `use crate::{..}` groups
/// included), resolved to the longest known module.
fn edges() -> BTreeMap<String, BTreeSet<String>> {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let modules: BTreeSet<String> = files.iter().map(|f| module_of(&src, f)).collect();
    let mut graph = BTreeMap::new();
    for f in &files {
        let me = module_of(&src, f);
        if me == "main" || me == "lib" {
            continue;
        }
        let text = std::fs::read_to_string(f).unwrap();
        // Unit tests may reach anywhere; the graph is about the code.
        let code = text.split("#[cfg(test)]").next().unwrap();
        let mut deps = BTreeSet::new();
        let mut add = |path: &str| {
            let segs: Vec<&str> = path.split("::").collect();
            for n in (1..=segs.len()).rev() {
                let m = segs[..n].join("::");
                if modules.contains(&m) {
                    if m != me {
                        deps.insert(m);
                    }
                    return;
                }
            }
        };
        for (i, _) in code.match_indices("crate::") {
            let rest = &code[i + 7..];
            let path: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            let path = path.trim_end_matches(':');
            if rest[path.len()..].starts_with("::{") || rest[path.len()..].starts_with('{') {
                let open = i + 7 + rest.find('{').unwrap();
                let close = open + code[open..].find('}').unwrap();
                for item in code[open + 1..close].split(',') {
                    let item = item.trim().split("::").next().unwrap_or("");
                    add(&format!("{path}::{item}"));
                }
            } else {
                add(path);
            }
        }
        graph.insert(me, deps);
    }
    graph
}

#[test]
fn no_import_circles() {
    let g = edges();
    assert!(g.len() > 30, "found only {} modules", g.len());
    // Depth-first search for a back edge; report the circle it closes.
    fn visit(
        m: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(m.to_string(), 1);
        stack.push(m.to_string());
        for d in g.get(m).into_iter().flatten() {
            match state.get(d.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = stack.iter().position(|s| s == d).unwrap();
                    let mut c = stack[at..].to_vec();
                    c.push(d.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(d, g, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(m.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for m in g.keys() {
        if state.get(m.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(m, &g, &mut state, &mut stack) {
                panic!("import circle: {}", c.join(" -> "));
            }
        }
    }
}

#[test]
fn the_gpu_path_takes_nothing_from_the_mirrors() {
    for (m, deps) in edges() {
        let gpu_side = ["gpu", "build", "texture", "render", "model"]
            .iter()
            .any(|p| m == *p || m.starts_with(&format!("{p}::")));
        if gpu_side {
            let bad: Vec<_> = deps.iter().filter(|d| d.starts_with("cpu")).collect();
            assert!(bad.is_empty(), "{m} uses the CPU mirrors {bad:?}");
        }
        // The mirrors read data layouts and models, never the GPU's own code.
        if m.starts_with("cpu::") {
            let bad: Vec<_> = deps
                .iter()
                .filter(|d| {
                    d.starts_with("gpu")
                        || d.starts_with("build")
                        || *d == "render::cone_march"
                        || *d == "render::raster"
                })
                .collect();
            assert!(bad.is_empty(), "the mirror {m} uses GPU code {bad:?}");
        }
    }
}

/// The library without its default features pulls in neither the viewer's crates nor the
/// report's (`cargo tree` resolves without building).
#[test]
fn the_library_alone_pulls_no_viewer_or_report_crates() {
    let tree = |features: &[&str]| -> String {
        let out = std::process::Command::new(env!("CARGO"))
            .args(["tree", "-e", "normal", "--prefix", "none", "--offline"])
            .args(features)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let names = |t: &str| -> BTreeSet<String> {
        t.lines()
            .filter_map(|l| l.split_whitespace().next())
            .map(str::to_string)
            .collect()
    };
    let heavy = [
        "winit",
        "egui",
        "egui-wgpu",
        "egui-winit",
        "plotters",
        "nv-flip",
    ];
    let lib = names(&tree(&["--no-default-features"]));
    assert!(lib.contains("wgpu"), "{lib:?}");
    for c in heavy {
        assert!(!lib.contains(c), "the library without features pulls {c}");
    }
    // The defaults (the binary's) do pull them: the check above is not vacuous.
    let full = names(&tree(&[]));
    for c in heavy {
        assert!(full.contains(c), "the default features lack {c}");
    }
}
