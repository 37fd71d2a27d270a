//! The checked-in header is current, and compiles as C and C++.

use std::path::{Path, PathBuf};
use std::process::Command;

fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn generated() -> Vec<u8> {
    let dir = crate_dir();
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_crate(&dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header");
    let mut out = Vec::new();
    bindings.write(&mut out);
    out
}

#[test]
fn the_checked_in_header_is_what_cbindgen_generates() {
    let path = crate_dir().join("include/mdwt.h");
    let now = generated();
    if std::env::var_os("MDWT_BLESS").is_some() {
        std::fs::write(&path, &now).unwrap();
    }
    let checked_in = std::fs::read(&path).unwrap_or_default();
    assert!(
        checked_in == now,
        "{} is stale: regenerate it with `MDWT_BLESS=1 cargo test -p mdwt-capi --test capi header`",
        path.display()
    );
}

/// Compiles `source` (syntax only) with `compiler` and `flags`; `false` when the
/// compiler is not installed.
fn compiles(compiler: &str, flags: &[&str], source: &Path) -> bool {
    let include = crate_dir().join("include");
    let out = match Command::new(compiler)
        .args(flags)
        .arg("-fsyntax-only")
        .arg("-I")
        .arg(&include)
        .arg(source)
        .output()
    {
        Ok(out) => out,
        Err(_) => return false,
    };
    assert!(
        out.status.success(),
        "{compiler} {flags:?} {}: {}",
        source.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    true
}

#[test]
fn the_header_compiles_as_strict_c_and_cpp() {
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("use.c");
    std::fs::write(
        &c,
        "#include \"mdwt.h\"\nint main(void) { MdwtSettings s; return (int)mdwt_settings_default(&s); }\n",
    )
    .unwrap();
    let have_cc = compiles(
        "cc",
        &["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror"],
        &c,
    );
    let examples = crate_dir().join("../../examples/c");
    let have_cxx = compiles(
        "c++",
        &["-std=c++11", "-Wall", "-Wextra", "-pedantic", "-Werror"],
        &examples.join("smoke.cpp"),
    );
    if have_cc {
        compiles(
            "cc",
            &["-std=c99", "-Wall", "-Wextra", "-Werror"],
            &examples.join("render.c"),
        );
    }
    // The machine has both (Debian's gcc and g++); say so if a host lacks them.
    if !(have_cc && have_cxx) {
        eprintln!("skipped: cc {have_cc}, c++ {have_cxx}");
    }
}
