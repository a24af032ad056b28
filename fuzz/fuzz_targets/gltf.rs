//! The human loader (`raycast_gen::human::HumanModel::from_slice`, what `--human FILE.glb`
//! reads) with the default part table.
#![no_main]
use std::sync::OnceLock;

use raycast_gen::human::{HumanModel, PartTable};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    static PARTS: OnceLock<PartTable> = OnceLock::new();
    let parts = PARTS.get_or_init(PartTable::game_engine);
    let _ = HumanModel::from_slice(data, "case.glb", parts);
});
