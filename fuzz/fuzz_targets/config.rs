//! The pipeline config as the CLI reads it (`config_file::parse`: TOML into `PipelineConfig`, then
//! `validate`), and a pipeline built from every config that passes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use roadwatch::pipeline::{Pipeline, PipelineConfig};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(config) = toml::from_str::<PipelineConfig>(text) else {
        return;
    };
    if config.validate().is_ok() {
        let _ = Pipeline::new(config);
    }
});
