//! Sets the shared library's SONAME (`libldf.so.<abi_major>`) from Cargo.toml's
//! `[package.metadata.ldf] abi_major`, and passes the ABI major and target to the code
//! (the C smoke test needs the target triple to drive the `cc` crate).

use std::fs;

fn main() {
    let manifest = fs::read_to_string("Cargo.toml").expect("read Cargo.toml");
    let abi_major: u32 = manifest
        .lines()
        .find_map(|l| l.trim().strip_prefix("abi_major"))
        .and_then(|rest| rest.trim().strip_prefix('='))
        .and_then(|v| v.trim().parse().ok())
        .expect("Cargo.toml must set [package.metadata.ldf] abi_major = <integer>");
    println!("cargo:rustc-env=LDF_ABI_MAJOR={abi_major}");
    let target = std::env::var("TARGET").unwrap();
    println!("cargo:rustc-env=LDF_BUILD_TARGET={target}");
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap();
    if os == "linux" || os == "freebsd" || os == "android" {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libldf.so.{abi_major}");
    } else if os == "macos" {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-install_name,@rpath/libldf.{abi_major}.dylib");
    }
    println!("cargo:rerun-if-changed=Cargo.toml");
    println!("cargo:rerun-if-changed=build.rs");
}
