//! The README's two commands decide "no Vulkan driver" the way the Vulkan loader does, and never
//! call apt when a driver exists (scripts/vulkan.sh, with a fake apt-get that records its calls).

use std::path::PathBuf;
use std::process::Command;

/// Sources scripts/vulkan.sh with `env` and a PATH whose apt-get and sudo only record that they
/// ran; returns whether apt-get was called.
fn calls_apt(tag: &str, env: &[(&str, String)]) -> bool {
    let d = std::env::temp_dir().join(format!("hitex-scripts-{tag}-{}", std::process::id()));
    let bin = d.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let log = d.join("apt.log");
    let _ = std::fs::remove_file(&log);
    for tool in ["apt-get", "sudo"] {
        let p = bin.join(tool);
        let body = if tool == "sudo" {
            "#!/bin/sh\n\"$@\"\n".to_string()
        } else {
            format!("#!/bin/sh\necho \"$@\" >> {}\n", log.display())
        };
        std::fs::write(&p, body).unwrap();
        Command::new("chmod").arg("+x").arg(&p).status().unwrap();
    }
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/vulkan.sh");
    let mut cmd = Command::new("bash");
    cmd.arg("-c")
        .arg(format!(". {}", script.display()))
        .env("PATH", format!("{}:/usr/bin:/bin", bin.display()))
        .env_remove("VK_DRIVER_FILES")
        .env_remove("VK_ICD_FILENAMES")
        .env_remove("HITEX_ICD_DIRS");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    log.exists()
}

#[test]
fn vulkan_sh_installs_only_without_a_driver() {
    let d = std::env::temp_dir().join(format!("hitex-icd-{}", std::process::id()));
    let (with, without) = (d.join("with"), d.join("without"));
    std::fs::create_dir_all(&with).unwrap();
    std::fs::create_dir_all(&without).unwrap();
    std::fs::write(with.join("gpu_icd.json"), "{}").unwrap();
    let dirs = |a: &PathBuf| format!("/no/such/dir:{}", a.display());
    // A driver in the second folder searched (the old `ls A B` failed when the first was absent).
    assert!(!calls_apt("with", &[("HITEX_ICD_DIRS", dirs(&with))]));
    assert!(calls_apt("without", &[("HITEX_ICD_DIRS", dirs(&without))]));
    // An explicit driver file wins over the folders, as in the loader.
    let file = with.join("gpu_icd.json").display().to_string();
    assert!(!calls_apt(
        "file",
        &[
            ("VK_DRIVER_FILES", file),
            ("HITEX_ICD_DIRS", dirs(&without))
        ]
    ));
    assert!(calls_apt(
        "nofile",
        &[("VK_ICD_FILENAMES", "/no/such.json".to_string())]
    ));
}
