//! Compiles the C reference robot side (`robot-c/`) into two test programs with the `cc`
//! crate's compiler: its self-test (watchdog, encode/decode) and a robot that speaks the
//! protocol on stdin/stdout, which the Rust tests drive (`tests/robot_c.rs`).

use std::path::PathBuf;
use std::process::Command;

fn main() {
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let dir = PathBuf::from("robot-c");
    for f in [
        "engram_robot.c",
        "engram_robot.h",
        "selftest.c",
        "stdio_robot.c",
    ] {
        println!("cargo:rerun-if-changed=robot-c/{f}");
    }
    let compiler = cc::Build::new()
        .warnings(true)
        .extra_warnings(true)
        .flag_if_supported("-std=c99")
        .get_compiler();
    for (name, main) in [
        ("robot_c_selftest", "selftest.c"),
        ("robot_c_stdio", "stdio_robot.c"),
    ] {
        let exe = out.join(name);
        let status = compiler
            .to_command()
            .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O1", "-o"])
            .arg(&exe)
            .arg(dir.join(main))
            .arg(dir.join("engram_robot.c"))
            .status()
            .expect("running the C compiler");
        assert!(status.success(), "compiling robot-c/{main} failed");
        println!("cargo:rustc-env={}={}", name.to_uppercase(), exe.display());
    }
    let _ = Command::new("true");
}
