#![no_main]
//! Fuzz target `read_off`: see tests/fuzzing/mod.rs (shared with tests/mutation.rs).

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/fuzzing/mod.rs"]
mod fuzzing;

fuzz_target!(|data: &[u8]| {
    fuzzing::run("read_off", data);
});
